"""Built-in start_points plugins."""
