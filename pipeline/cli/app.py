"""The `dpfractal` command: registration of every command and the one exit-status table.

Exit status (EXIT_STATUS): 0 done; 1 the run failed for a reason outside the job (a task raised,
no scheduler answered, the operating system refused a read or a write); 2 a user error (a
config, an option, a store, a window) or a usage error from the parser; 3 damaged data in a
store; 128 + the signal for SIGINT (130) and SIGTERM (143). Expected failures are one line on
stderr; anything else is a programming error and keeps its traceback.
"""

from __future__ import annotations

import contextlib
import functools
import importlib
import logging
import os
import re
import signal
import sys
import threading
from collections.abc import Callable, Iterable, Iterator
from typing import Any

import typer

try:  # typer >= 0.20 vendors its own click: its parser raises these, not the `click` package's
    from typer._click import exceptions as parser_errors
except ImportError:  # older typer uses click itself
    from click import exceptions as parser_errors  # type: ignore[no-redef]

from pipeline.errors import Interrupted, RunFailed, StoreDamaged, UserError

# `app` is made on first use (__getattr__ below).
__all__ = ["EXIT_STATUS", "HOMES", "app", "entry", "main", "shorten"]  # noqa: F822

# Where each command lives: its module under pipeline.cli, whose COMMANDS register it, in the
# order `dpfractal --help` lists them. `dpfractal CMD ...` imports and registers CMD's module
# alone (a tenth of a config error's time); --help, and a name that is no command, all of them
# (tests/test_startup.py checks this table against the modules).
HOMES = {
    "run": "jobs",
    "resume": "jobs",
    "status": "jobs",
    "submit": "jobs",
    "extend": "horizons",
    "verify": "verify",
    "render": "pictures",
    "pyramid": "pictures",
    "evolution": "pictures",
    "zoom": "zoom",
    "zoom-video": "video",
    "explore": "explore",
    "energetics": "experiments",
    "perturbation": "experiments",
    "buds": "chaos",
    "dimension": "dimension",
    "sweep-summary": "sweeps",
    "sweep-video": "sweeps",
}


def _os_error(exc: OSError) -> str:
    # "No space left on device: /path/to/file", the path shortened if it is very long.
    if exc.strerror is None:
        return str(exc)
    where = "" if exc.filename is None else f": {exc.filename}"
    return f"{exc.strerror}{where}"


def _is_task_failed(exc: BaseException) -> bool:
    # compute.TaskFailed, without importing the task code (numba, zarr) to ask: a task can only
    # have failed once that module is loaded.
    tasks = sys.modules.get("pipeline.compute.tasks")
    return tasks is not None and isinstance(exc, tasks.TaskFailed)


# (error type or test, exit status, the one line it prints); the first matching row applies.
EXIT_STATUS: tuple[
    tuple[type[BaseException] | Callable[[BaseException], bool], int, Callable[[Any], str]], ...
] = (
    (UserError, 2, str),
    (_is_task_failed, 1, lambda exc: f"{exc}; finished tiles are kept, rerun to continue"),
    (RunFailed, 1, str),
    (StoreDamaged, 3, str),
    (OSError, 1, _os_error),
)
# Words longer than this are shown shortened: a 5 MB path must not become a 5 MB line.
LONGEST_WORD = 200


def shorten(message: str, longest: int = LONGEST_WORD) -> str:
    """The message with every word longer than `longest` characters cut in the middle."""
    keep = longest // 2 - 2

    def cut(match: re.Match[str]) -> str:
        word = match.group(0)
        return f"{word[:keep]}…({len(word):,} characters)…{word[-keep:]}"

    return re.sub(rf"\S{{{longest + 1},}}", cut, message)


def _error(message: str) -> None:
    typer.echo(f"error: {shorten(message)}", err=True)


def _with_exit_status(command: Callable[..., Any]) -> Callable[..., Any]:
    """The command, with the errors of EXIT_STATUS turned into one line and their status."""

    @functools.wraps(command)
    def run(*args: Any, **kwargs: Any) -> Any:
        try:
            return command(*args, **kwargs)
        except KeyboardInterrupt as exc:
            number = exc.signal_number if isinstance(exc, Interrupted) else signal.SIGINT
            store = exc.store if isinstance(exc, Interrupted) else None
            kept = f"; finished tiles are kept: dpfractal resume {store}" if store else ""
            _error(f"{'terminated' if number == signal.SIGTERM else 'interrupted'}{kept}")
            raise typer.Exit(128 + number) from None
        except Exception as exc:
            for kind, status, line in EXIT_STATUS:
                if (
                    isinstance(kind, type)
                    and isinstance(exc, kind)
                    or (not isinstance(kind, type) and kind(exc))
                ):
                    _error(line(exc))
                    raise typer.Exit(status) from None
            raise

    return run


def _summary(command: Callable[..., Any]) -> str:
    # The command list shows the docstring's whole first paragraph, wrapped, rather than
    # click's first 45 characters and "..." (tests/test_cli.py::test_help_...).
    paragraph = (command.__doc__ or "").strip().split("\n\n")[0]
    return " ".join(paragraph.split())


def _name_arguments(command: Any) -> None:
    # STORE and CONFIGS in usage lines and argument lists, as command-line users read them.
    for sub in getattr(command, "commands", {}).values():
        for param in sub.params:
            if param.param_type_name == "argument" and param.metavar is None:
                param.metavar = param.name.upper()


@contextlib.contextmanager
def _signals_interrupt() -> Iterator[None]:
    """SIGINT and SIGTERM raise Interrupted in the driver, so both stop a run the same way."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def interrupt(number: int, _frame: object) -> None:
        raise Interrupted(number)

    previous = {
        number: signal.signal(number, interrupt) for number in (signal.SIGINT, signal.SIGTERM)
    }
    try:
        yield
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler)


def _app(modules: Iterable[str]) -> typer.Typer:
    """The `dpfractal` app with the commands of these modules of pipeline.cli."""
    app = typer.Typer(
        name="dpfractal",
        help="The double pendulum flip-time fractal: compute maps into zarr stores and draw them.",
        no_args_is_help=True,
        add_completion=False,
        pretty_exceptions_enable=False,
        rich_markup_mode=None,
    )
    app.callback()(_group)  # a group, even with one command registered
    for name in modules:
        for command, example in importlib.import_module(f"pipeline.cli.{name}").COMMANDS:
            app.command(epilog=f"Example:  {example}", short_help=_summary(command))(
                _with_exit_status(command)
            )
    return app


def _group() -> None:
    # The app's callback: no options of its own; it makes a one-command app a group.
    pass


def __getattr__(name: str) -> typer.Typer:
    # `app`, every command registered, on first use (tests and documentation tools); main()
    # builds its own, of the command it runs.
    if name != "app":
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    app = _app(dict.fromkeys(HOMES.values()))
    globals()["app"] = app
    return app


def main(argv: list[str] | None = None) -> int:
    """Run the command line (argv without the program name) and return its exit status."""
    if not logging.getLogger().handlers:
        logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    args = sys.argv[1:] if argv is None else argv
    home = HOMES.get(args[0]) if args else None
    command = typer.main.get_command(
        _app(dict.fromkeys(HOMES.values()) if home is None else [home])
    )
    _name_arguments(command)
    try:
        with _signals_interrupt():
            result = command.main(args=argv, prog_name="dpfractal", standalone_mode=False)
    except parser_errors.NoArgsIsHelpError as exc:  # `dpfractal` alone: the help
        exc.show()
        return exc.exit_code
    except parser_errors.UsageError as exc:  # one line, and where to look
        where = f"dpfractal {exc.ctx.info_name} --help" if exc.ctx and exc.ctx.parent else None
        _error(exc.format_message() + (f" (see {where})" if where else " (see dpfractal --help)"))
        return exc.exit_code
    except parser_errors.ClickException as exc:
        _error(exc.format_message())
        return exc.exit_code
    except typer.Abort:
        _error("interrupted")
        return 130
    return result if isinstance(result, int) else 0


def entry() -> None:
    """The `dpfractal` console script: `main()` on the process's arguments, then exit.

    The exit skips the interpreter's teardown, which only frees what the command loaded (numba's
    and LLVM's compiled code, zarr's and dask's modules): a second or more of a small job's
    time on 2 busy cores (scripts/bench_startup.py). Everything a command writes is closed by
    the command itself before it returns; the streams and logging are flushed here.
    """
    status = main()
    logging.shutdown()
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(OSError, ValueError):  # a closed pipe has nothing to flush
            stream.flush()
    os._exit(status)
