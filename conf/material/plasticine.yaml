# plasticine: calibrated by `dough calibrate` against the real exp01 logs.
# Fitted: flow_stress_pa, rolling_stress_factor, sink_slope, bow_wave, back_flow, spread.
# The other fields are priors (docs/SIMULATOR.md).
# Fit error (mean and spread curves of all start methods, seeds [0, 1, 2, 3, 4, 5]):
# IoU RMSE 0.031, max height RMSE 2.33 mm, height at S RMSE 2.16 mm;
# spread RMSE: iou 0.0187, max_height_mm 1.11, height_at_s_mm 0.682.
defaults:
  - base
  - _self_

name: plasticine
color_bgr:
- 1.0
- 67.0
- 165.0
flow_stress_pa: 6731.161133161554
rolling_stress_factor: 4.196875
compaction_factor: 1.0
sink_slope: 0.1598125
reference_speed_m_s: 0.02
rate_exponent: 0.0
relax_angle_deg: 80.0
cohesion_m: 0.0
granular: false
bow_wave: 0.5196875
spring_back: 0.05
crack_thickness_m: 0.0
split_thickness_m: 0.0
stick_probability: 0.0
stick_fraction: 0.0
spread: 0.36
back_flow: 0.0
back_reach_m: 0.06
fit:
  fitted:
  - flow_stress_pa
  - rolling_stress_factor
  - sink_slope
  - bow_wave
  - back_flow
  - spread
  data: exp01 (T4.0, end target, no shrink; centroid_2d, centroid_3d, highest_point);
    sim N = 6
  iou_rmse: 0.0313
  max_height_rmse_mm: 2.333
  height_at_s_rmse_mm: 2.156
  sd_rmse:
    iou: 0.0187
    max_height_mm: 1.1094
    height_at_s_mm: 0.6822
  objective: 5.853
  rolls_error: null
  median_rolls_error: null
  long_runs_error: null
  final_iou_error: null
  evaluations: 6
