"""Errors raised for bad user input: each names the file, the field and the fix."""


class FileError(ValueError):
    """An input file is invalid; the message starts with ``source: field:`` where known."""

    def __init__(self, message: str, *, source: str | None = None, field: str | None = None):
        where = ": ".join(part for part in (source, field) if part)
        super().__init__(f"{where}: {message}" if where else message)
        self.source = source
        self.field = field


class ScenarioError(FileError):
    """A scenario file or spec is invalid; the message names the field and what is allowed."""


class SweepError(FileError):
    """A sweep file is invalid; the message names the field and what is allowed."""


class ConfigError(ValueError):
    """A run option (controller parameter, horizon, batch size, ...) is invalid."""


class Interrupted(Exception):  # noqa: N818 - a signal, not a failure
    """A run stopped by SIGINT/SIGTERM after saving its work; the CLI exits with status 130."""

    exit_code = 130
