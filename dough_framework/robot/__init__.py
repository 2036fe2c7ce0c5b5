"""The WidowX-250s arm model (kinematics, reachability, stroke motion) that the simulated
rig and the real arm's plugin share."""
