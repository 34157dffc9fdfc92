"""The experiment machinery: run folders, checkpoints and resume, the commands behind the CLI (train, sweep, evaluate, plot, demo),
sweeps, the paper's grids, reading results, figures, claims, the report, horizons, the benchmark."""
