# Progress of a sweep (conf/config.yaml enables it for every sweep): as each job ends,
# a job_status.json in its folder and the sweep's status (runs finished, failed,
# running, waiting, rate, time left) as a bar on a terminal or a line otherwise; the
# final status once, at the end. From another terminal: dough sweep-status <sweep dir>
sweep_progress:
  _target_: dough_framework.experiments.sweep_progress.SweepProgress
