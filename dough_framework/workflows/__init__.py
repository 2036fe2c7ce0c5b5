"""Workflows above the kernel: episode runners that compose configs and run the loop
(replay of recordings, import of the original rig's captures, material calibration)."""
