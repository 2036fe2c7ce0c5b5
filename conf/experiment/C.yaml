# @package _global_
# Experiment C, end points: Target vs Current on the largest target T4.5; Play-Doh,
# Highest-Point, shrink disabled; N = 3, T_max = 300 s.
#   dough run experiment=C      (6 runs)
defaults:
  - /hydra/paper_sweep
  - override /target: t4_5
  - override /material: play_doh
  - override /start_point: highest_point
  - override /shrink: disabled

t_max: 300.0

hydra:
  sweeper:
    params:
      end_point: target,current
      seed: 0,1,2
