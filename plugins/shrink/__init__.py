"""Built-in shrink plugins."""
