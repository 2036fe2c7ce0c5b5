# kinetic_sand: calibrated by `dough calibrate` against the real exp01 logs.
# Fitted: flow_stress_pa, crack_thickness_m, stick_probability, stick_fraction.
# The other fields are priors (docs/SIMULATOR.md).
# Fit error (mean curves of all start methods, seeds [0, 1, 2]):
# IoU RMSE 0.049, max height RMSE 2.42 mm,
# rolls before the stop off by 3.0, final IoU off by 0.039.
defaults:
  - base
  - _self_

name: kinetic_sand
color_bgr:
- 79.0
- 40.0
- 68.0
flow_stress_pa: 1968.5068004273728
rolling_stress_factor: 1.0
sink_slope: 0.5
reference_speed_m_s: 0.02
rate_exponent: 0.0
relax_angle_deg: 40.0
cohesion_m: 0.0005
granular: true
bow_wave: 0.6
spring_back: 0.0
crack_thickness_m: 0.005446239214354148
stick_probability: 0.9072478427360982
stick_fraction: 0.289162267171107
fit:
  fitted:
  - flow_stress_pa
  - crack_thickness_m
  - stick_probability
  - stick_fraction
  data: exp01 (T4.0, end target, no shrink; centroid_2d, centroid_3d, highest_point);
    sim N = 3
  iou_rmse: 0.0494
  max_height_rmse_mm: 2.421
  rolls_error: 3.0
  final_iou_error: 0.039
  evaluations: 60
