"""Built-in whole-plan policies."""
