"""File I/O that every layer may use: atomic writes (atomic.py). It imports no other part
of crossrender."""
