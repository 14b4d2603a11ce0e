"""`python -m piston_cli` is the same as the `granpiston` command."""

from piston_cli.cli import entry

entry()
