"""Error types that the CLI turns into clear messages and exit codes."""

from __future__ import annotations


class InputError(Exception):
    """Bad user input: names the file, the field path (and YAML line) and what is wrong.

    The CLI prints ``str(err)`` and exits with code 2.
    """

    def __init__(self, message: str, file: str | None = None, path: str | None = None,
                 line: int | None = None):
        self.message = message
        self.file = file
        self.path = path
        self.line = line
        super().__init__(str(self))

    def __str__(self) -> str:
        parts = []
        if self.file:
            parts.append(self.file + (f":{self.line}" if self.line is not None else ""))
        if self.path:
            parts.append(self.path)
        return ": ".join(parts + [self.message])


class PowerFlowError(Exception):
    """The Newton power flow did not converge (or the case has no solution)."""


class OutputError(Exception):
    """An output file cannot be written (exists, locked by another run, ...). Exit code 2."""


class ClusterError(Exception):
    """The Dask cluster cannot run the study (its workers lack this pfscreen, the
    scheduler went away). The CLI prints the message and exits with code 1."""
