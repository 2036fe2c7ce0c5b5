# kinetic_sand: calibrated by `dough calibrate` against the real exp01 logs.
# Fitted: flow_stress_pa, crack_thickness_m, stick_probability, stick_fraction, rolling_stress_factor
# (issue 12: crack_thickness_m, stick_probability, rolling_stress_factor refitted; spread 0.15 set by hand;
# session 12: split_thickness_m 11 mm, the minimum of a scan of the fit error on seeds 0-9).
# The other fields are priors (docs/SIMULATOR.md).
# Fit error (mean and spread curves of all start methods, seeds [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]):
# IoU RMSE 0.096, max height RMSE 2.21 mm, height at S RMSE 4.26 mm;
# spread RMSE: iou 0.133, max_height_mm 0.899, height_at_s_mm 1.2,
# rolls before the stop off by 1.9 (median by 1.0, share of runs >= 5 rolls by 0.01), final IoU off by 0.087.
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
split_thickness_m: 0.011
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
  iou_rmse: 0.0957
  max_height_rmse_mm: 2.21
  height_at_s_rmse_mm: 4.255
  sd_rmse:
    iou: 0.1332
    max_height_mm: 0.8993
    height_at_s_mm: 1.1975
  objective: 17.771
  rolls_error: 1.92
  median_rolls_error: 1.0
  long_runs_error: 0.011
  final_iou_error: 0.0869
  evaluations: 12
