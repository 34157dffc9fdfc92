"""The experiment machinery: run folders, checkpoints and resume, the commands behind the CLI,
sweeps, the paper's grids, reading results, figures, claims, the report, horizons, the benchmark."""
