"""Subcommands of the `dough` command line."""
