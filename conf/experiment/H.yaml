# @package _global_
# Experiment H, look-ahead planning: the heuristic (Highest-Point / Target /
# Shrink-Disabled), the heuristic with the gated shrink, and the lookahead policy, on
# Play-Doh and plasticine, targets T4.0, T4.5 and the printed ellipse (4.5 x 3.5 in),
# 10 seeds each, T_max = 300 s. The planner and the world do not share a model: each
# run draws its own material (30 % spread of the stresses and the rate exponent) and
# the arm has the real rig's positioning errors.
#   dough run experiment=H      (180 runs; then: dough report outputs/experiments/H/<time>)
defaults:
  - /hydra/paper_sweep

t_max: 300.0
material:
  spread: 0.3
actuator:
  calibration_error_m: 0.0015
  repeatability_m: 0.001

hydra:
  sweeper:
    params:
      +contender: heuristic,heuristic_gated,lookahead
      material: play_doh,plasticine
      target: t4_0,t4_5,ellipse
      seed: range(0,10)
