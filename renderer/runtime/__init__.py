"""Runtime plumbing: scratch buffers, the thread pool, the kernel cache, warm-up. No algorithm lives here."""
