# plasticine: prior values (docs/SIMULATOR.md); not yet calibrated.
defaults:
  - base
  - _self_

name: plasticine
color_bgr:
- 1.0
- 67.0
- 165.0
flow_stress_pa: 8000.0
rolling_stress_factor: 4.0
sink_slope: 0.1
relax_angle_deg: 80.0
cohesion_m: 0.0
bow_wave: 0.5
spring_back: 0.05
crack_thickness_m: 0.0
stick_probability: 0.0
stick_fraction: 0.0
fit:
  fitted: []
  data: ''
  iou_rmse: null
  max_height_rmse_mm: null
  evaluations: 0
