"""The `dpfractal` command line: app (registration, the exit-status table, signals), jobs,
verify, pictures, zoom, experiments, shared options, progress and reports. Nothing else in the
project imports it.
"""

from typing import Any

from pipeline.cli.app import entry, main

# `app` is the Typer app, every command registered, made on first use (pipeline/cli/app.py):
# `main` builds only the command it runs. Importing the submodule bound the name to it.
globals().pop("app")
__all__ = ["app", "entry", "main"]  # noqa: F822


def __getattr__(name: str) -> Any:
    if name != "app":
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    from pipeline.cli.app import app

    return app
