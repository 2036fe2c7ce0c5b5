# One machine, all cores: hydra-joblib-launcher with one worker process per core
# (n_jobs: -1). Pick fewer with hydra.launcher.n_jobs=N.
defaults:
  - joblib

n_jobs: -1
backend: loky
prefer: processes
