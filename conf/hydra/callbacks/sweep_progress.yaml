# Progress of a sweep: one status line (runs done, running, failed, time left) each
# time a job ends, and a job_status.json in each job folder. Any sweep:
#   dough run -m seed=0,1,2 hydra/callbacks=sweep_progress
# From another terminal: python -m dough_framework.experiments.sweep_progress <sweep dir>
sweep_progress:
  _target_: dough_framework.experiments.sweep_progress.SweepProgress
