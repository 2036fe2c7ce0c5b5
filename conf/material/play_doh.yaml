# play_doh: prior values (docs/SIMULATOR.md); not yet calibrated.
defaults:
  - base
  - _self_

name: play_doh
color_bgr:
- 51.0
- 79.0
- 16.0
flow_stress_pa: 5000.0
rolling_stress_factor: 4.0
sink_slope: 0.1
relax_angle_deg: 80.0
cohesion_m: 0.0
bow_wave: 0.5
spring_back: 0.02
crack_thickness_m: 0.0
stick_probability: 0.0
stick_fraction: 0.0
fit:
  fitted: []
  data: ''
  iou_rmse: null
  max_height_rmse_mm: null
  evaluations: 0
