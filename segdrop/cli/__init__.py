"""The command line (`segdrop …`): parses arguments, calls the library, maps errors to exit codes
(`exits`). No physics. `app` is the Typer app, `bench` its benchmark sub-commands, `docgen` the
documentation site's sources (`make docs`)."""
from .app import app, main

__all__ = ["app", "main"]
