# play_doh: calibrated by `dough calibrate` against the real exp01 logs.
# Fitted: flow_stress_pa, sink_slope, bow_wave, spread, back_flow, back_reach_m.
# The other fields are priors (docs/SIMULATOR.md).
# Fit error (mean and spread curves of all start methods, seeds [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]):
# IoU RMSE 0.020, max height RMSE 1.84 mm, height at S RMSE 2.38 mm;
# spread RMSE: iou 0.0205, max_height_mm 0.841, height_at_s_mm 0.78.
defaults:
  - base
  - _self_

name: play_doh
color_bgr:
- 51.0
- 79.0
- 16.0
flow_stress_pa: 32997.1
rolling_stress_factor: 1.0
compaction_factor: 1.0
sink_slope: 0.417865
reference_speed_m_s: 0.02
rate_exponent: 0.3
relax_angle_deg: 80.0
cohesion_m: 0.0
granular: false
bow_wave: 0.320996
spring_back: 0.02
crack_thickness_m: 0.0
split_thickness_m: 0.0
stick_probability: 0.0
stick_fraction: 0.0
spread: 0.27
back_flow: 0.0607962
back_reach_m: 0.0747193
moulded_height_m: 0.0177
fit:
  fitted:
  - flow_stress_pa
  - sink_slope
  - bow_wave
  - spread
  - back_flow
  - back_reach_m
  data: exp01 (T4.0, end target, no shrink; centroid_2d, centroid_3d, highest_point);
    sim N = 10
  iou_rmse: 0.0197
  max_height_rmse_mm: 1.837
  height_at_s_rmse_mm: 2.378
  sd_rmse:
    iou: 0.0205
    max_height_mm: 0.8408
    height_at_s_mm: 0.7801
  objective: 5.231
  rolls_error: null
  median_rolls_error: null
  long_runs_error: null
  final_iou_error: null
  evaluations: 24
