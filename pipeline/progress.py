"""A rich progress bar for job runs: tiles, points/s and time left."""

from __future__ import annotations

import time
from types import TracebackType

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    ProgressColumn,
    Task,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)
from rich.text import Text

from pipeline.scheduler import TaskStats

__all__ = ["RichProgress"]


class _PointsPerSecond(ProgressColumn):
    def render(self, task: Task) -> Text:
        rate = task.fields.get("rate")
        return Text(f"{rate:,.0f} points/s" if rate else "– points/s", style="progress.data.speed")


class RichProgress:
    """Progress of one job's tasks on a rich console (hidden when it is not a terminal)."""

    def __init__(self, label: str, console: Console | None = None) -> None:
        self._label = label
        self._bar = Progress(
            TextColumn("[bold]{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("tasks"),
            _PointsPerSecond(),
            TimeElapsedColumn(),
            TextColumn("ETA"),
            TimeRemainingColumn(),
            console=console,
            transient=False,
        )
        self._task_id = self._bar.add_task(label, total=None, rate=0.0)
        self._points = 0
        self._started = time.perf_counter()

    def __enter__(self) -> RichProgress:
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
        self._bar.update(self._task_id, total=tasks, completed=0)

    def advance(self, stats: TaskStats) -> None:
        self._points += stats.points
        rate = self._points / max(time.perf_counter() - self._started, 1e-9)
        self._bar.update(self._task_id, advance=1, rate=rate)
