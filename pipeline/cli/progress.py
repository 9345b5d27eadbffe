"""What the command line shows while it works: consoles, a job's progress bar, picture bars."""

from __future__ import annotations

import time
from types import TracebackType

import rich.progress
from rich.console import Console
from rich.text import Text

__all__ = ["JobProgress", "console", "step_bar"]

# soft_wrap: long paths and messages stay on one line for grep and for tests.
console = Console(highlight=False, soft_wrap=True)


class _PointsPerSecond(rich.progress.ProgressColumn):
    def render(self, task: rich.progress.Task) -> Text:
        rate = task.fields.get("rate")
        return Text(f"{rate:,.0f} points/s" if rate else "– points/s", style="progress.data.speed")


class JobProgress:
    """Progress of one job's tasks on a rich console (hidden when it is not a terminal).

    A `compute.ProgressReporter`: `start` with the work planned, `advance` after each task.
    The bar and its ETA count tasks, or with `count="cells"` the cells each task integrates
    (an extension's tasks differ a hundredfold in work).
    """

    def __init__(self, label: str, console: Console | None = None, count: str = "tasks") -> None:
        if count not in ("tasks", "cells"):
            raise ValueError(f"count: 'tasks' or 'cells', got {count!r}")
        self._by_cells = count == "cells"
        self._bar = rich.progress.Progress(
            rich.progress.TextColumn("[bold]{task.description}"),
            rich.progress.BarColumn(),
            rich.progress.MofNCompleteColumn(),
            rich.progress.TextColumn(count),
            _PointsPerSecond(),
            rich.progress.TimeElapsedColumn(),
            rich.progress.TextColumn("ETA"),
            rich.progress.TimeRemainingColumn(),
            console=console,
            transient=False,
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


def step_bar() -> rich.progress.Progress:
    """A transient bar for picture work (frames, levels, tiles), shown only on a terminal."""
    return rich.progress.Progress(
        rich.progress.TextColumn("{task.description}"),
        rich.progress.BarColumn(),
        rich.progress.MofNCompleteColumn(),
        rich.progress.TimeElapsedColumn(),
        console=console,
        transient=True,
        disable=not console.is_terminal,
    )
