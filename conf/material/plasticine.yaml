# plasticine: calibrated by `dough calibrate` against the real exp01 logs.
# Fitted: flow_stress_pa, rolling_stress_factor, sink_slope, bow_wave, back_flow, spread, back_reach_m.
# The other fields are priors (docs/SIMULATOR.md).
# Fit error (mean and spread curves of all start methods, seeds [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]):
# IoU RMSE 0.024, max height RMSE 1.22 mm, height at S RMSE 1.03 mm;
# spread RMSE: iou 0.0194, max_height_mm 1.03, height_at_s_mm 0.688.
defaults:
  - base
  - _self_

name: plasticine
color_bgr:
- 1.0
- 67.0
- 165.0
flow_stress_pa: 7053.08
rolling_stress_factor: 4.98199
compaction_factor: 1.0
sink_slope: 0.0998272
reference_speed_m_s: 0.02
rate_exponent: 0.0
relax_angle_deg: 80.0
cohesion_m: 0.0
granular: false
bow_wave: 0.59957
spring_back: 0.05
crack_thickness_m: 0.0
split_thickness_m: 0.0
stick_probability: 0.0
stick_fraction: 0.0
spread: 0.36
back_flow: 0.0148674
back_reach_m: 0.0665446
moulded_height_m: 0.0183
density_kg_m3: 1800.0
plate_friction: 0.5
fit:
  fitted:
  - flow_stress_pa
  - rolling_stress_factor
  - sink_slope
  - bow_wave
  - back_flow
  - spread
  - back_reach_m
  data: exp01 (T4.0, end target, no shrink; centroid_2d, centroid_3d, highest_point);
    sim N = 10
  iou_rmse: 0.0239
  max_height_rmse_mm: 1.222
  height_at_s_rmse_mm: 1.034
  sd_rmse:
    iou: 0.0194
    max_height_mm: 1.0269
    height_at_s_mm: 0.688
  objective: 4.09
  rolls_error: null
  median_rolls_error: null
  long_runs_error: null
  final_iou_error: null
  evaluations: 24
