# @package _global_
# Experiment H: the heuristic with the gated shrink (push only when the model predicts
# it beats the roll).
defaults:
  - override /policy: heuristic
  - override /start_point: highest_point
  - override /end_point: target
  - override /shrink: gated
