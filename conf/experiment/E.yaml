# @package _global_
# Experiment E, target sizes: T3.5 / T4.0 / T4.5, reported as the increase of IoU over
# each run's initial IoU; Play-Doh, Highest-Point, end point Target, shrink disabled;
# N = 3, T_max = 300 s.
#   dough run experiment=E      (9 runs)
defaults:
  - /hydra/paper_sweep
  - override /material: play_doh
  - override /start_point: highest_point
  - override /end_point: target
  - override /shrink: disabled

t_max: 300.0

hydra:
  sweeper:
    params:
      target: t3_5,t4_0,t4_5
      seed: 0,1,2
