# @package _global_
# Experiment H: the look-ahead policy (model-predictive, dough_framework/lookahead/).
defaults:
  - override /policy: lookahead
