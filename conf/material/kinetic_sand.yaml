# kinetic_sand: calibrated by `dough calibrate` against the real exp01 logs.
# Fitted: flow_stress_pa, crack_thickness_m, stick_probability, stick_fraction, spread.
# The other fields are priors (docs/SIMULATOR.md).
# Fit error (mean and spread curves of all start methods, seeds [0, 1, 2, 3, 4, 5]):
# IoU RMSE 0.048, max height RMSE 2.14 mm, height at S RMSE 4.72 mm;
# spread RMSE: iou 0.0491, max_height_mm 1.03, height_at_s_mm 1.13,
# rolls before the stop off by 3.6, final IoU off by 0.056.
defaults:
  - base
  - _self_

name: kinetic_sand
color_bgr:
- 79.0
- 40.0
- 68.0
flow_stress_pa: 3336.2547059002163
rolling_stress_factor: 1.0
sink_slope: 0.5
reference_speed_m_s: 0.02
rate_exponent: 0.0
relax_angle_deg: 40.0
cohesion_m: 0.0005
granular: true
bow_wave: 0.6
spring_back: 0.0
crack_thickness_m: 0.00584635823096546
stick_probability: 0.8400237812469934
stick_fraction: 0.3743410715686902
spread: 0.09
fit:
  fitted:
  - flow_stress_pa
  - crack_thickness_m
  - stick_probability
  - stick_fraction
  - spread
  data: exp01 (T4.0, end target, no shrink; centroid_2d, centroid_3d, highest_point);
    sim N = 6
  iou_rmse: 0.0478
  max_height_rmse_mm: 2.14
  height_at_s_rmse_mm: 4.715
  sd_rmse:
    iou: 0.0491
    max_height_mm: 1.0308
    height_at_s_mm: 1.1349
  objective: 12.011
  rolls_error: 3.56
  final_iou_error: 0.0563
  evaluations: 4
