# plasticine: calibrated by `dough calibrate` against the real exp01 logs.
# Fitted: flow_stress_pa, rolling_stress_factor, sink_slope, bow_wave.
# The other fields are priors (docs/SIMULATOR.md); spread 0.27 is Play-Doh's fitted
# value, not fitted for plasticine.
# Fit error (mean curves of all start methods, seeds [0, 1, 2]):
# IoU RMSE 0.028, max height RMSE 2.16 mm.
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
sink_slope: 0.1598125
reference_speed_m_s: 0.02
rate_exponent: 0.0
relax_angle_deg: 80.0
cohesion_m: 0.0
granular: false
bow_wave: 0.5196875
spring_back: 0.05
crack_thickness_m: 0.0
stick_probability: 0.0
stick_fraction: 0.0
spread: 0.27
fit:
  fitted:
  - flow_stress_pa
  - rolling_stress_factor
  - sink_slope
  - bow_wave
  data: exp01 (T4.0, end target, no shrink; centroid_2d, centroid_3d, highest_point);
    sim N = 3
  iou_rmse: 0.028
  max_height_rmse_mm: 2.164
  rolls_error: null
  final_iou_error: null
  evaluations: 30
