"""Built-in end_points plugins."""
