"""The orchestration that writes: the suite runner and its markers (suite.py), the
reference cache's store (cache.py), the Dask executor (dask_executor.py) and the studies
(study.py). It runs the harness (comparisons) and writes through reports."""
