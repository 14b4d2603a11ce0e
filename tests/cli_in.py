"""The granpiston command run in-process from a working directory of the test's choosing."""

from __future__ import annotations

import os

from click.testing import CliRunner

from piston_cli.cli import main


def invoke(cwd, *args):
    old = os.getcwd()
    try:
        os.chdir(cwd)
        return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)
    finally:
        os.chdir(old)
