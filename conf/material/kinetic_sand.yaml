# kinetic_sand: calibrated by `dough calibrate` against the real exp01 logs.
# Fitted: flow_stress_pa, crack_thickness_m, stick_probability, stick_fraction.
# The other fields are priors (docs/SIMULATOR.md).
# Fit error (mean curves of all start methods, seeds [0, 1, 2]):
# IoU RMSE 0.077, max height RMSE 2.15 mm,
# rolls before the stop off by 2.9, final IoU off by 0.048.
defaults:
  - base
  - _self_

name: kinetic_sand
color_bgr:
- 79.0
- 40.0
- 68.0
flow_stress_pa: 1994.122091868921
rolling_stress_factor: 1.0
sink_slope: 0.5
relax_angle_deg: 40.0
cohesion_m: 0.0005
granular: true
bow_wave: 0.6
spring_back: 0.0
crack_thickness_m: 0.005033776529043915
stick_probability: 0.9744484320282937
stick_fraction: 0.20965882506370545
fit:
  fitted:
  - flow_stress_pa
  - crack_thickness_m
  - stick_probability
  - stick_fraction
  data: exp01 (T4.0, end target, no shrink; centroid_2d, centroid_3d, highest_point);
    sim N = 3
  iou_rmse: 0.0767
  max_height_rmse_mm: 2.151
  rolls_error: 2.89
  final_iou_error: 0.0485
  evaluations: 60
