# kinetic_sand: calibrated by `dough calibrate` against the real exp01 logs.
# Fitted: flow_stress_pa, crack_thickness_m, stick_probability, stick_fraction, rolling_stress_factor
# (issue 12: crack_thickness_m, stick_probability, rolling_stress_factor refitted; spread 0.15 set by hand).
# The other fields are priors (docs/SIMULATOR.md).
# Fit error (mean and spread curves of all start methods, seeds [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]):
# IoU RMSE 0.110, max height RMSE 2.30 mm, height at S RMSE 4.45 mm;
# spread RMSE: iou 0.139, max_height_mm 0.89, height_at_s_mm 1.12,
# rolls before the stop off by 2.3 (median by 1.0, share of runs >= 5 rolls by 0.09), final IoU off by 0.110.
defaults:
  - base
  - _self_

name: kinetic_sand
color_bgr:
- 79.0
- 40.0
- 68.0
flow_stress_pa: 3336.2547059002163
rolling_stress_factor: 8.0
compaction_factor: 1.0
sink_slope: 0.5
reference_speed_m_s: 0.02
rate_exponent: 0.0
relax_angle_deg: 40.0
cohesion_m: 0.0005
granular: true
bow_wave: 0.6
spring_back: 0.0
crack_thickness_m: 0.0005
split_thickness_m: 0.0
stick_probability: 0.466667
stick_fraction: 0.3743410715686902
spread: 0.15
back_flow: 0.0
back_reach_m: 0.06
moulded_height_m: 0.0168
density_kg_m3: 1600.0
plate_friction: null
fit:
  fitted:
  - flow_stress_pa
  - crack_thickness_m
  - stick_probability
  - stick_fraction
  - rolling_stress_factor
  data: exp01 (T4.0, end target, no shrink; centroid_2d, centroid_3d, highest_point);
    sim N = 10
  iou_rmse: 0.1095
  max_height_rmse_mm: 2.299
  height_at_s_rmse_mm: 4.452
  sd_rmse:
    iou: 0.139
    max_height_mm: 0.8897
    height_at_s_mm: 1.1185
  objective: 19.803
  rolls_error: 2.27
  median_rolls_error: 1.0
  long_runs_error: 0.089
  final_iou_error: 0.11
  evaluations: 12
