"""Built-in stops plugins."""
