"""The zoom video: its windows, a real encode decoded again, resuming, and bad input."""

from __future__ import annotations

import math
from pathlib import Path

import av
import numpy as np
import pytest
from conftest import chunk_bytes
from hypothesis import given
from hypothesis import strategies as st
from typer.testing import CliRunner

from pipeline.cli import app, main
from pipeline.compute import run_job
from pipeline.config import load_job
from pipeline.pictures import Window, zoom_windows

EXTENT = Window((-math.pi, math.pi), (-math.pi, math.pi))


@given(
    st.floats(-3.0, 3.0),
    st.floats(-3.0, 3.0),
    st.floats(1.0, 1e4),
    st.integers(2, 90),
)
def test_windows_shrink_geometrically_from_the_whole_map_and_stay_inside(
    x: float, y: float, depth: float, frames: int
) -> None:
    windows = zoom_windows(EXTENT, (x, y), depth, frames)
    assert len(windows) == frames and windows[0] == EXTENT
    widths = [w.theta1[1] - w.theta1[0] for w in windows]
    assert widths[-1] == pytest.approx(2 * math.pi / depth)
    for a, b in zip(widths, widths[1:], strict=False):
        assert b == pytest.approx(a / depth ** (1 / (frames - 1)))
    for window in windows:
        assert -math.pi - 1e-12 <= window.theta1[0] and window.theta1[1] <= math.pi + 1e-12
        assert -math.pi - 1e-12 <= window.theta2[0] and window.theta2[1] <= math.pi + 1e-12


@pytest.fixture
def store(tmp_path: Path) -> Path:
    job = load_job(
        {
            "physics": {"model": "point"},
            "flip": {"t_max": 5.0},
            "grid": {"theta1": ["-pi", "pi"], "theta2": ["-pi", "pi"], "resolution": [40, 40]},
            "store": str(tmp_path / "map.zarr"),
            "cluster": {"workers": 0},
            "zooms": {"bud": {"theta1": [1.1, 2.2], "theta2": [0.8, 1.7]}},
        }
    )
    run_job(job)
    return job.store


def _frames(path: Path) -> list[np.ndarray]:
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        assert stream.codec_context.name == "h264" and stream.average_rate == 30
        return [frame.to_ndarray(format="rgb24") for frame in container.decode(stream)]


def test_a_zoom_video_computes_the_frames_the_map_cannot_give_and_resumes(
    store: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["zoom-video", str(store), "bud", "--frames", "6", "--depth", "10", "--size", "24"]
    assert main([*argv, "--out", str(tmp_path / "out"), "--workers", "0"]) == 0
    out = capsys.readouterr().out
    assert "2 from the stored map, 4 computed (0 of them already in their stores)" in out
    frames = _frames(tmp_path / "out" / "map-bud-zoom.mp4")
    assert len(frames) == 6 and frames[0].shape == (24 + 18, 24, 3)  # the frame and its caption
    assert all(
        np.abs(a.astype(int) - b).mean() > 0.5 for a, b in zip(frames, frames[1:], strict=False)
    )
    frame_stores = sorted((tmp_path / "map-bud-video-24x24-depth10-6frames").glob("frame-*.zarr"))
    assert [p.name for p in frame_stores] == [f"frame-{k:04d}.zarr" for k in (2, 3, 4, 5)]
    # Stopped mid-way (a frame lost a tile): only that is computed again, to the same bytes.
    before = {path.name: chunk_bytes(path) for path in frame_stores}
    (frame_stores[1] / "status" / "c" / "0" / "0").unlink()
    assert main([*argv, "--out", str(tmp_path / "again"), "--workers", "0"]) == 0
    assert "(3 of them already in their stores)" in capsys.readouterr().out
    assert {path.name: chunk_bytes(path) for path in frame_stores} == before
    assert len(_frames(tmp_path / "again" / "map-bud-zoom.mp4")) == 6


@pytest.mark.parametrize(
    ("options", "message"),
    [
        (["nowhere"], "no zoom 'nowhere'"),
        (["bud", "--depth", "0.5"], "--depth: expected a finite factor >= 1"),
        (["bud", "--frames", "1"], "--frames: expected at least 2"),
        (["bud", "--size", "1"], "--size: expected 2 to 4096 px"),
        (["bud", "--size", "9000"], "--size: expected 2 to 4096 px"),
        (["bud", "--fps", "0"], "--fps: expected 1 to 240"),
    ],
)
def test_bad_zoom_videos_are_one_line_exit_2_and_write_nothing(
    store: Path, tmp_path: Path, options: list[str], message: str
) -> None:
    result = CliRunner().invoke(
        app, ["zoom-video", str(store), *options, "--out", str(tmp_path / "o")]
    )
    assert result.exit_code == 2, result.output
    assert message in result.output and "Traceback" not in result.output
    assert not (tmp_path / "o").exists() and not list(tmp_path.glob("map-bud-video*"))
