"""Built-in plugins: the paper's policies, the simulated rig, replay and hardware."""
