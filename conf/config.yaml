# The default run: the simulated rig (sensor=sim actuator=sim), Play-Doh, target T4.0,
# the paper's best policy (the heuristic policy with Highest-Point start, Target end,
# no shrink), T_max = 300 s.
defaults:
  - run_base
  - policy: heuristic
  - start_point: highest_point
  - end_point: target
  - shrink: disabled
  - sensor: sim
  - actuator: sim
  - target: t4_0
  - rig: pinhole
  - material: play_doh
  - observers: [progress, recorder, report]
  - _self_
  - experiment: null                        # experiment=A..G (after _self_: it sets the sweep dir)
  - override hydra/launcher: local          # sweeps run in parallel, one job per core
  - override hydra/callbacks: sweep_progress

hydra:
  run:
    dir: outputs/runs/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: outputs/sweeps/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}
  job:
    chdir: false
