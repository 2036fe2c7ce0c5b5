# play_doh: calibrated by `dough calibrate` against the real exp01 logs.
# Fitted: flow_stress_pa, sink_slope, bow_wave, spread, back_flow, back_reach_m, rolling_stress_factor.
# The other fields are priors (docs/SIMULATOR.md).
# (session 11: flow_stress_pa, rolling_stress_factor, sink_slope, bow_wave, back_flow refitted from a soft press and a stiff roll, the basin of plasticine's fit.)
# Fit error (mean and spread curves of all start methods, seeds [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]):
# IoU RMSE 0.022, max height RMSE 2.09 mm, height at S RMSE 1.42 mm;
# spread RMSE: iou 0.0162, max_height_mm 0.827, height_at_s_mm 0.741.
defaults:
  - base
  - _self_

name: play_doh
color_bgr:
- 51.0
- 79.0
- 16.0
flow_stress_pa: 8326.1
rolling_stress_factor: 3.57142
compaction_factor: 1.0
sink_slope: 0.345783
reference_speed_m_s: 0.02
rate_exponent: 0.3
relax_angle_deg: 80.0
cohesion_m: 0.0
granular: false
bow_wave: 0.550915
spring_back: 0.02
crack_thickness_m: 0.0
split_thickness_m: 0.0
stick_probability: 0.0
stick_fraction: 0.0
spread: 0.27
back_flow: 0.0
back_reach_m: 0.0747193
moulded_height_m: 0.0177
density_kg_m3: 1400.0
plate_friction: 0.5
fit:
  fitted:
  - flow_stress_pa
  - sink_slope
  - bow_wave
  - spread
  - back_flow
  - back_reach_m
  - rolling_stress_factor
  data: exp01 (T4.0, end target, no shrink; centroid_2d, centroid_3d, highest_point);
    sim N = 10
  iou_rmse: 0.0218
  max_height_rmse_mm: 2.088
  height_at_s_rmse_mm: 1.42
  sd_rmse:
    iou: 0.0162
    max_height_mm: 0.8265
    height_at_s_mm: 0.7406
  objective: 4.648
  rolls_error: null
  median_rolls_error: null
  long_runs_error: null
  final_iou_error: null
  evaluations: 30
