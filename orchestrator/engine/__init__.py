"""The master: FMU binding (the only place that touches fmpy's FMI classes), one work folder per loaded
system, the feedthrough-ordered schedule, the step plan and loop (`Simulation`), the checks and observers of
its rows, results.csv, progress and Ctrl-C handling. Generic: it knows FMI and SSP, nothing of quadrotors."""
