"""User-facing errors of the CLI: one line on stderr and a fixed exit code, no traceback."""

from __future__ import annotations

EXIT_USAGE = 2
"""Bad input: missing file, broken JSON, out-of-range value, bad flag."""
EXIT_REJECTED = 3
"""The design is well-formed but cannot be built (e.g. a motor does not fit)."""


class CliError(Exception):
    """Raised by a command to end with ``message`` on stderr and ``exit_code``."""

    def __init__(self, message: str, exit_code: int = EXIT_USAGE) -> None:
        super().__init__(message)
        self.exit_code = exit_code
