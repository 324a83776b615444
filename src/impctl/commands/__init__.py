"""Subcommands of the impctl CLI that are not owned by one domain."""
