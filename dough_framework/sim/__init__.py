"""The embedded simulated rig: dough physics, RGB-D camera and the WidowX-250s."""
