# @package _global_
# Experiment B, start points: Centroid-2D / Centroid-3D / Highest-Point on Play-Doh and
# plasticine; target T4.0, end point Target, shrink disabled; N = 3, T_max = 300 s.
# (The same runs as A without kinetic sand: the report reuses A's runs for B.)
#   dough run experiment=B      (18 runs)
defaults:
  - /hydra/paper_sweep
  - override /target: t4_0
  - override /end_point: target
  - override /shrink: disabled

t_max: 300.0

hydra:
  sweeper:
    params:
      material: play_doh,plasticine
      start_point: centroid_2d,centroid_3d,highest_point
      seed: 0,1,2
