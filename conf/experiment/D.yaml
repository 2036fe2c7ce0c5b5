# @package _global_
# Experiment D, shrink: disabled / Forward-Shrink / Side-Shrink (and the gated shrink,
# Side-Shrink only when the model predicts it beats the roll) on the smallest target
# T3.5; Play-Doh, Highest-Point, end point Target; N = 3, T_max = 300 s. As in the paper,
# the report counts a shrink-enabled run only if a shrink action was executed in it.
# The simulated dough gets more than 4 mm past T3.5 in about one run in five (6 of
# seeds 0-29), so D sweeps 30 seeds per setting to count a few shrink runs, not 3.
#   dough run experiment=D      (120 runs, about 3 min on 2 cores)
defaults:
  - /hydra/paper_sweep
  - override /target: t3_5
  - override /material: play_doh
  - override /start_point: highest_point
  - override /end_point: target

t_max: 300.0

hydra:
  sweeper:
    params:
      shrink: disabled,forward,side,gated
      seed: range(0,30)
