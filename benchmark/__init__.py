"""leakbench's benchmark package: configuration, protocol, metrics, tasks and the command line
(`python -m benchmark`); `benchmark.reports` and `benchmark.perf` hold the scripts."""
