# T3.5: the paper's printed circle of 3.5 inch (detected in the first frame).
defaults:
  - circle
  - _self_
diameter_in: 3.5
