"""The `dpfractal` command: registration of every command and the one exit-status table.

Exit status (EXIT_STATUS): 0 done; 1 the run failed for a reason outside the job (a task raised,
no scheduler answered: finished tiles are kept); 2 a user error (a config, an option, a store,
a window), or a usage error from the parser; 130 interrupted. Expected failures are one line on
stderr; anything else is a programming error and keeps its traceback.
"""

from __future__ import annotations

import functools
import logging
from collections.abc import Callable
from typing import Any

import typer

from pipeline.cli import experiments, jobs, pictures, zoom
from pipeline.errors import RunFailed, UserError

__all__ = ["EXIT_STATUS", "app", "main"]

# (error type, exit status, what the one line adds to the error's own message)
EXIT_STATUS: tuple[tuple[type[Exception], int, str], ...] = (
    (UserError, 2, ""),
    (RunFailed, 1, "; finished tiles are kept, rerun to continue"),
)

app = typer.Typer(
    name="dpfractal",
    help="The double pendulum flip-time fractal: compute maps into zarr stores and draw them.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


def _error(message: str) -> None:
    typer.echo(f"error: {message}", err=True)


def _with_exit_status(command: Callable[..., Any]) -> Callable[..., Any]:
    """The command, with the errors of EXIT_STATUS turned into one line and their status."""

    @functools.wraps(command)
    def run(*args: Any, **kwargs: Any) -> Any:
        try:
            return command(*args, **kwargs)
        except Exception as exc:
            for kind, status, suffix in EXIT_STATUS:
                if isinstance(exc, kind):
                    _error(f"{exc}{suffix}")
                    raise typer.Exit(status) from None
            raise

    return run


for module in (jobs, pictures, zoom, experiments):
    for command, example in module.COMMANDS:
        app.command(epilog=f"Example:  {example}")(_with_exit_status(command))


def main(argv: list[str] | None = None) -> int:
    """Run the command line (argv without the program name) and return its exit status."""
    if not logging.getLogger().handlers:
        logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    command = typer.main.get_command(app)
    try:
        result = command.main(args=argv, prog_name="dpfractal", standalone_mode=False)
    except typer.TyperException as exc:  # usage errors from typer's parser, exit status 2
        show = getattr(exc, "show", None)
        show() if show is not None else _error(exc.format_message())
        return exc.exit_code
    except typer.Abort:
        _error("aborted")
        return 130
    return result if isinstance(result, int) else 0
