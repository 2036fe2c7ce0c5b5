# @package _global_
# Experiment F, differentiable start point: the DCD start point (Wu et al. 2021) toward
# T4.5 for each material, end point Target, shrink disabled; N = 3, T_max = 300 s. The
# report plots the Chamfer distance per iteration and runs the synthetic part (a source
# cloud deformed into the target by gradient descent on the DCD) with its loss curve.
#   dough run experiment=F      (9 runs)
defaults:
  - /hydra/paper_sweep
  - override /target: t4_5
  - override /start_point: dcd
  - override /end_point: target
  - override /shrink: disabled

t_max: 300.0

hydra:
  sweeper:
    params:
      material: play_doh,plasticine,kinetic_sand
      seed: 0,1,2
