"""Built-in actuators plugins."""
