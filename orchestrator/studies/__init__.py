"""Many runs: metrics, sweep files and their cases, the worker session, the executors (serial, processes,
Dask), the sweep, and the comparison of the switching functions (a sweep preset with its conclusions)."""
