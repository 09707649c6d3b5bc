"""Studies over many runs and the analyses behind them: the linear analysis of the attitude loop (SPEC §18,
`linear`) and the paired Monte Carlo statistics and physical chattering measures (SPEC §19, `statistics`)."""
