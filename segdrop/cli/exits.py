"""The CLI's exit codes and its one-line error exit (shared by `cli` and `cli_bench`)."""
from __future__ import annotations

import typer

from ..inputs.schema import one_line

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130


def fail(message: str, code: int = EXIT_BAD_INPUT):
    """Print ``error: <message>`` (one line) on stderr and exit with ``code`` (default 2: bad input)."""
    typer.echo(f"error: {one_line(message)}", err=True)
    raise typer.Exit(code)
