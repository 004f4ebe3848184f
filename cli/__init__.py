"""The `crossrender` command line (cli/commands.py), the leaf above every other part."""

from .commands import app, main

__all__ = ["app", "main"]
