"""What the command line shows while it works: consoles, a job's progress bar, picture bars."""

from __future__ import annotations

import functools
import time
from types import TracebackType
from typing import TYPE_CHECKING

# rich loads when something is printed, not for `--help` or a config error, which typer and
# the error line answer without it (tests/test_startup.py).
if TYPE_CHECKING:
    import rich.progress
    from rich.console import Console

__all__ = ["JobProgress", "step_bar", "terminal"]


@functools.cache
def terminal() -> Console:
    """The command line's one console, made on first use."""
    from rich.console import Console

    # soft_wrap: long paths and messages stay on one line for grep and for tests.
    return Console(highlight=False, soft_wrap=True)


@functools.cache
def _points_per_second() -> type[rich.progress.ProgressColumn]:
    import rich.progress
    from rich.table import Column
    from rich.text import Text

    class PointsPerSecond(rich.progress.ProgressColumn):
        def __init__(self) -> None:
            super().__init__(table_column=Column(no_wrap=True))

        def render(self, task: rich.progress.Task) -> Text:
            rate = task.fields.get("rate")
            shown = f"{_short(rate)} points/s" if rate else "– points/s"
            return Text(shown, style="progress.data.speed")

    return PointsPerSecond


def _short(number: float) -> str:
    # 4.35 M rather than 4,352,061: the bar's line must fit 80 columns.
    for limit, suffix in ((1e9, " G"), (1e6, " M"), (1e3, " k")):
        if number >= limit:
            return f"{number / limit:.3g}{suffix}"
    return f"{number:.3g}"


def _fixed(text: str) -> rich.progress.TextColumn:
    # A column that is never wrapped onto a second line.
    import rich.progress
    from rich.table import Column

    return rich.progress.TextColumn(text, table_column=Column(no_wrap=True))


def _label() -> rich.progress.TextColumn:
    # A long store name is cut with "…" rather than pushing the bar onto two lines
    # (tests/test_progress.py).
    import rich.progress
    from rich.table import Column

    return rich.progress.TextColumn(
        "[bold]{task.description}",
        table_column=Column(no_wrap=True, overflow="ellipsis", max_width=22),
    )


class JobProgress:
    """Progress of one job's tasks on a rich console (hidden when it is not a terminal).

    A `compute.ProgressReporter`: `start` with the work planned, `advance` after each task.
    The bar and its ETA count tasks, or with `count="cells"` the cells each task integrates
    (an extension's tasks differ a hundredfold in work). On `console`, by default `terminal()`.
    """

    def __init__(self, label: str, console: Console | None = None, count: str = "tasks") -> None:
        import rich.progress
        from rich.table import Column

        if count not in ("tasks", "cells"):
            raise ValueError(f"count: 'tasks' or 'cells', got {count!r}")
        self._by_cells = count == "cells"
        self._bar = rich.progress.Progress(
            _label(),
            # The bar takes what the other columns leave of the terminal's width.
            rich.progress.BarColumn(bar_width=None),
            rich.progress.MofNCompleteColumn(table_column=Column(no_wrap=True)),
            _fixed(count),
            _points_per_second()(),
            # No elapsed time: the report after the bar says how long the run took.
            _fixed("ETA"),
            rich.progress.TimeRemainingColumn(table_column=Column(no_wrap=True)),
            console=terminal() if console is None else console,
            transient=False,
            expand=True,
        )
        self._task_id = self._bar.add_task(label, total=None, rate=0.0)
        self._points = 0
        self._started = time.perf_counter()

    def __enter__(self) -> JobProgress:
        self._bar.start()
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self._bar.stop()

    def start(self, tasks: int, points: int) -> None:
        self._started = time.perf_counter()
        self._bar.update(self._task_id, total=points if self._by_cells else tasks, completed=0)

    def advance(self, points: int) -> None:
        self._points += points
        rate = self._points / max(time.perf_counter() - self._started, 1e-9)
        self._bar.update(self._task_id, advance=points if self._by_cells else 1, rate=rate)


def step_bar(on: Console | None = None) -> rich.progress.Progress:
    """A transient bar for picture work (frames, levels, tiles), shown only on a terminal."""
    import rich.progress
    from rich.table import Column

    on = terminal() if on is None else on
    return rich.progress.Progress(
        _label(),
        rich.progress.BarColumn(bar_width=None),
        rich.progress.MofNCompleteColumn(table_column=Column(no_wrap=True)),
        rich.progress.TimeElapsedColumn(table_column=Column(no_wrap=True)),
        console=on,
        transient=True,
        disable=not on.is_terminal,
        expand=True,
    )
