"""Many runs and the analyses behind them: metrics, sweep files and their cases, the worker session, the
executors (serial, processes, Dask), the sweep, the comparison of the switching functions (a sweep preset
with its conclusions), the linear analysis of the attitude loop (model §18, `linear`) and the paired Monte
Carlo statistics and physical chattering measures (model §19, `statistics`)."""
