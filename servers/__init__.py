"""Servers that run beside dough_framework (on a robot's computer); each one is also
usable standalone from this folder, e.g. ``python3 -m widowx_bridge``."""
