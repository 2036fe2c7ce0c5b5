# @package _global_
# A 320x240 simulated camera (half the D435 colour stream) and the target-detection
# radii that go with it: small fixtures and fast tests. Use: `dough run +resolution=qvga`.
sensor:
  camera:
    width: 320
    height: 240
    fx: 305
    fy: 305
    cx: 160
    cy: 120
target:
  hough_min_radius: 20
  hough_max_radius: 90
  hough_min_dist: 90
