# T4.5: the paper's printed circle of 4.5 inch (detected in the first frame).
defaults:
  - circle
  - _self_
diameter_in: 4.5
