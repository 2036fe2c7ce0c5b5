# @package _global_
# Experiment A, materials: Play-Doh / plasticine / kinetic sand x the three start-point
# methods; target T4.0, end point Target, shrink disabled; N = 3 seeds, T_max = 300 s.
#   dough run experiment=A      (27 runs; then: dough report outputs/experiments/A)
defaults:
  - /hydra/paper_sweep
  - override /target: t4_0
  - override /end_point: target
  - override /shrink: disabled

t_max: 300.0

hydra:
  sweeper:
    params:
      material: play_doh,plasticine,kinetic_sand
      start_point: centroid_2d,centroid_3d,highest_point
      seed: 0,1,2
