"""Exceptions that the CLI turns into one clear line on stderr and a non-zero exit code."""


class GranpistonError(Exception):
    """Base class: a user-facing error. Its message is printed as is, without a traceback."""

    exit_code = 1


class ConfigError(GranpistonError):
    """Bad run configuration: the message names the key, the bad value and the allowed range."""

    exit_code = 2


class OutputError(GranpistonError):
    """The output path cannot be used (exists without --overwrite, not writable, ...)."""

    exit_code = 3


class RunInterrupted(GranpistonError):
    """The run was stopped by SIGINT/SIGTERM; a checkpoint and the flushed output remain."""

    exit_code = 130
