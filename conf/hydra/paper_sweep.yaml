# Shared layout of the paper's experiment sweeps (conf/experiment/*.yaml include it):
# a multirun on the local parallel launcher, one folder per experiment and start time,
# one job folder per condition named by its swept values, e.g.
#   outputs/experiments/A/2024-05-14_21-16-43/material=play_doh,seed=0,start_point=highest_point
# and a progress line (runs done, running, failed, time left) as jobs finish.
defaults:
  - override launcher: local
  - override callbacks: sweep_progress

mode: MULTIRUN
sweep:
  dir: outputs/experiments/${hydra.runtime.choices.experiment}/${now:%Y-%m-%d_%H-%M-%S}
  subdir: ${hydra.job.override_dirname}
job:
  config:
    override_dirname:
      exclude_keys: [experiment]
