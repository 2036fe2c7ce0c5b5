# @package _global_
# Experiment G, tactile: the resisting force of each material, 5 presses a fixed depth
# into the freshly moulded dough (the paper's FSR test). It is not a rolling run, so it
# has its own command (dough_framework/hardware/tactile.py):
#   dough tactile                                  # simulated rig, all three materials
#   dough tactile --real --port /dev/ttyACM0       # FSR board + WidowX bridge
# writing tactile.md / tactile.json / <material>.png into outputs/tactile.
# `dough run experiment=G` stops at once and prints this pointer.
hydra:
  callbacks:
    point_to_command:
      _target_: dough_framework.experiments.definitions.PointToCommand
      experiment: G
      command: dough tactile
