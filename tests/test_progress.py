"""The command line's progress bars on a real rich console: one line each, whatever the width."""

from __future__ import annotations

import io
import re

import pytest
from rich.console import Console

from pipeline.cli.progress import JobProgress, step_bar

ANSI = re.compile(r"\x1b\[[0-9;?]*[A-Za-z]")
LABELS = ["quickstart.zarr", "seed-10M-upper-bud-video-480x270-depth100-60frames-frame-0042.zarr"]


def _lines(console: Console) -> list[str]:
    """What a terminal shows: the refreshes split at carriage returns, escapes removed."""
    text = ANSI.sub("", console.file.getvalue())  # type: ignore[attr-defined]
    return [line for line in re.split(r"[\r\n]", text) if line.strip()]


def _terminal(width: int) -> Console:
    return Console(file=io.StringIO(), width=width, force_terminal=True, color_system=None)


@pytest.mark.parametrize("label", LABELS)
@pytest.mark.parametrize("count", ["tasks", "cells"])
def test_a_job_bar_fits_an_80_column_terminal_on_one_line(
    label: str, count: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("COLUMNS", "80")
    console = _terminal(80)
    with JobProgress(label, console=console, count=count) as progress:
        progress.start(1600, 1600 * 65_536)
        for _ in range(1234):
            progress.advance(65_536)
    lines = _lines(console)
    assert max(map(len, lines)) <= 80
    last = lines[-1]
    # The whole bar on its last line: label (cut with … if long), counts, rate and ETA.
    assert last.startswith(label[:10]) and "ETA" in last and "points/s" in last
    done, total = (1234, 1600) if count == "tasks" else (1234 * 65_536, 1600 * 65_536)
    assert f"{done}/{total} {count}" in last


def test_a_picture_bar_fits_an_80_column_terminal_on_one_line() -> None:
    console = _terminal(80)
    with step_bar(console) as bar:
        task = bar.add_task(LABELS[1], total=40)
        for _ in range(40):
            bar.advance(task)
            bar.refresh()
    lines = _lines(console)
    assert lines and max(map(len, lines)) <= 80
    assert "40/40" in lines[-1]
