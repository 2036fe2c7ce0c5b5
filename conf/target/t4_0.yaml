# T4.0: the paper's printed circle of 4.0 inch (detected in the first frame).
defaults:
  - circle
  - _self_
diameter_in: 4.0
