# @package _global_
# Experiment H's baseline: the paper's best heuristic (Highest-Point / Target /
# Shrink-Disabled).
defaults:
  - override /policy: heuristic
  - override /start_point: highest_point
  - override /end_point: target
  - override /shrink: disabled
