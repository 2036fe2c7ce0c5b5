# kinetic_sand: prior values (docs/SIMULATOR.md); not yet calibrated.
defaults:
  - base
  - _self_

name: kinetic_sand
color_bgr:
- 79.0
- 40.0
- 68.0
flow_stress_pa: 3000.0
rolling_stress_factor: 1.0
sink_slope: 0.5
relax_angle_deg: 40.0
cohesion_m: 0.0005
bow_wave: 0.6
spring_back: 0.0
crack_thickness_m: 0.005
stick_probability: 0.3
stick_fraction: 0.1
fit:
  fitted: []
  data: ''
  iou_rmse: null
  max_height_rmse_mm: null
  evaluations: 0
