"""Perception: one library that every sensor's frames go through."""
