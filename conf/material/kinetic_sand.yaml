# kinetic_sand: calibrated by `dough calibrate` against the real exp01 logs.
# Fitted: flow_stress_pa, crack_thickness_m, stick_probability.
# The other fields are priors (docs/SIMULATOR.md).
# Fit error (mean curves of all start methods, seeds [0, 1, 2]):
# IoU RMSE 0.043, max height RMSE 2.23 mm.
defaults:
  - base
  - _self_

name: kinetic_sand
color_bgr:
- 79.0
- 40.0
- 68.0
flow_stress_pa: 2206.926763378922
rolling_stress_factor: 1.0
sink_slope: 0.5
relax_angle_deg: 40.0
cohesion_m: 0.0005
bow_wave: 0.6
spring_back: 0.0
crack_thickness_m: 0.005022916666666665
stick_probability: 0.38333333333333336
stick_fraction: 0.1
fit:
  fitted:
  - flow_stress_pa
  - crack_thickness_m
  - stick_probability
  data: exp01 (T4.0, end target, no shrink; centroid_2d, centroid_3d, highest_point);
    sim N = 3
  iou_rmse: 0.0432
  max_height_rmse_mm: 2.229
  evaluations: 30
