# kinetic_sand: calibrated by `dough calibrate` against the real exp01 logs.
# Fitted: flow_stress_pa, crack_thickness_m, stick_probability, stick_fraction.
# The other fields are priors (docs/SIMULATOR.md).
# Fit error (mean curves of all start methods, seeds [0, 1, 2]):
# IoU RMSE 0.078, max height RMSE 2.79 mm,
# rolls before the stop off by 2.1, final IoU off by 0.036.
defaults:
  - base
  - _self_

name: kinetic_sand
color_bgr:
- 79.0
- 40.0
- 68.0
flow_stress_pa: 1000.0
rolling_stress_factor: 1.0
sink_slope: 0.5
relax_angle_deg: 40.0
cohesion_m: 0.0005
granular: true
bow_wave: 0.6
spring_back: 0.0
crack_thickness_m: 0.003796
stick_probability: 1.0
stick_fraction: 0.2354
fit:
  fitted:
  - flow_stress_pa
  - crack_thickness_m
  - stick_probability
  - stick_fraction
  data: exp01 (T4.0, end target, no shrink; centroid_2d, centroid_3d, highest_point);
    sim N = 3
  iou_rmse: 0.0778
  max_height_rmse_mm: 2.79
  rolls_error: 2.11
  final_iou_error: 0.0357
  evaluations: 60
