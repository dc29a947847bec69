"""Experiment grids (`bipedq sweep`) and the executor that runs them, and `bipedq report`'s runs,
on this machine's cores or on a Ray cluster (docs/sweeps.md).

- grid: a sweep file (configs/sweeps/*.toml) expanded into runs, each a `bipedq train` command;
- executor: jobs with dependencies, run by local processes or Ray tasks, resumable, one progress
  view; nothing in it knows about training;
- jobs: the training job (a `bipedq train` in a worker) and its progress watcher;
- view: the progress view (rich on a terminal, plain lines otherwise).
"""
