"""Hydra configuration shipped with the package (used as pkg://dough_framework.conf)."""
