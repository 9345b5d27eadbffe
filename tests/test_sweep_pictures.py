"""Pictures of a sweep's family: a PNG per map on one colour scale, a contact sheet, a summary."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
import yaml
from conftest import tiny_config
from PIL import Image

import kernels
from pipeline.cli import main
from pipeline.experiments.sweep_summary import island_area
from pipeline.pictures.colours import shade_times
from pipeline.pictures.sweeps import THUMBNAIL, read_maps, shared_scale
from pipeline.store import saved_job

SWEEP = {"physics.mass2": [0.5, 2.0], "physics.length2": [0.5, 1.0, 2.0]}


@pytest.fixture(scope="module")
def sweep_store(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("sweep")
    config = tiny_config("family.zarr", grid={"resolution": [32, 24], "tile": 8}) | {"sweep": SWEEP}
    config["physics"] = {"model": "point"}
    path = folder / "family.yaml"
    path.write_text(yaml.safe_dump(config, sort_keys=False))
    assert main(["run", str(path)]) == 0
    return folder / "family.zarr"


def _decoded(path: Path) -> np.ndarray:
    with Image.open(path) as image:
        return np.asarray(image.convert("RGB"))


def test_render_writes_each_map_on_one_colour_scale(sweep_store: Path, tmp_path: Path) -> None:
    out = tmp_path / "renders"
    assert main(["render", str(sweep_store), "--out", str(out)]) == 0
    job = saved_job(sweep_store)
    maps = read_maps(job)
    scale = shared_scale(maps)
    for one in maps:
        name = f"family-{one.label.replace(', ', '-')}-log-32x24.png"
        image = _decoded(out / name)
        times = xr.open_zarr(sweep_store).flip_time.sel(
            mass2=one.job.physics.mass2, length2=one.job.physics.length2
        )
        # One pixel per cell, theta2 upwards, each cell shaded on the shared scale.
        assert image.shape == (24, 32, 3)
        assert np.array_equal(image, shade_times(times.values[::-1], scale)[..., :3])
    # The island (black) grows with the second arm: the maps differ.
    first, last = (
        _decoded(out / f"family-mass2=2-length2={v}-log-32x24.png") for v in ("0.5", "2")
    )
    assert (first.sum(axis=2) == 0).sum() < (last.sum(axis=2) == 0).sum()


def test_the_contact_sheet_is_a_labelled_grid_of_the_maps(
    sweep_store: Path, tmp_path: Path
) -> None:
    out = tmp_path / "renders"
    assert main(["render", str(sweep_store), "--out", str(out)]) == 0
    sheet = _decoded(out / "family-contact-sheet-log.png")
    # 2 rows (mass2) x 3 columns (length2) of 192 x 144 thumbnails, each over a caption strip.
    height = round(24 * THUMBNAIL / 32) + 16
    assert sheet.shape == (2 * (height + 4) + 4, 3 * (THUMBNAIL + 4) + 4, 3)
    row, col = 1, 2  # mass2 = 2, length2 = 2: the last map, scaled up from its own PNG
    own = _decoded(out / "family-mass2=2-length2=2-log-32x24.png")
    top, left = 4 + row * (height + 4), 4 + col * (THUMBNAIL + 4)
    thumbnail = sheet[top : top + height - 16, left : left + THUMBNAIL]
    assert np.array_equal(thumbnail[::6, ::6], own)
    caption = sheet[top + height - 16 : top + height, left : left + THUMBNAIL]
    assert (caption.sum(axis=2) < 200).any()  # dark text on the white strip


def test_picture_commands_for_one_map_refuse_a_sweep(
    sweep_store: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["pyramid", str(sweep_store)]) == 2
    err = capsys.readouterr().err
    assert "holds a sweep of maps" in err and "Traceback" not in err
    assert main(["render", str(sweep_store), "--t-max", "1"]) == 2
    assert "--t-max:" in capsys.readouterr().err
    assert main(["render", str(sweep_store), "--theta1", "0", "1", "--theta2", "0", "1"]) == 2
    assert "--theta1:" in capsys.readouterr().err


def test_island_area_matches_the_seed_formula() -> None:
    # Equal point masses: the island is 2 cos θ1 + cos θ2 > 1, at each θ1 a θ2 section of
    # 2 arccos(1 - 2 cos θ1) where |θ1| < π/2 ... (PHYSICS.md); integrate it the slow way.
    physics = kernels.Pendulum(model="point", g=9.81, length=1.0, mass=1.0)
    theta1 = np.linspace(-math.pi, math.pi, 2_000_001)
    section = 2 * np.arccos(np.clip(1 - 2 * np.cos(theta1), -1, 1))
    slow = float(np.trapezoid(section, theta1))
    window = (-math.pi, math.pi)
    assert island_area(physics, "second", window, window) == pytest.approx(slow, rel=1e-6)
    # About 30 % of the full map (PHYSICS.md).
    assert 0.25 < slow / (2 * math.pi) ** 2 < 0.35


def test_sweep_summary_prints_a_row_per_map_and_writes_a_plot(
    sweep_store: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    plot = tmp_path / "summary.png"
    capsys.readouterr()
    assert main(["sweep-summary", str(sweep_store), "--plot", str(plot)]) == 0
    out = capsys.readouterr().out
    lines = [line for line in out.splitlines() if "mass2=" in line]
    assert len(lines) == 6
    status = xr.open_zarr(sweep_store).status.sel(mass2=2.0, length2=2.0).values
    row = next(line for line in lines if "mass2=2, length2=2" in line).split()
    assert row[-4] == f"{int((status == 3).sum()):,}"  # the island's stored cells
    assert row[-3] == f"{(status == 1).mean():.1%}"  # the fraction flipping by t_max
    with Image.open(plot) as image:
        assert image.size[0] > 400 and image.size[1] > 200


def test_sweep_video_shows_each_map_labelled_in_turn(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import av

    config = tiny_config("line.zarr", grid={"resolution": [32, 24], "tile": 8}) | {
        "sweep": {"physics.length2": [0.5, 2.0]}
    }
    path = tmp_path / "line.yaml"
    path.write_text(yaml.safe_dump(config, sort_keys=False))
    assert main(["run", str(path)]) == 0
    store = tmp_path / "line.zarr"
    out = tmp_path / "video"
    argv = ["sweep-video", str(store), "--out", str(out), "--fps", "4", "--seconds", "0.5"]
    assert main(argv) == 0
    assert "(4 frames, 2 maps)" in capsys.readouterr().out
    with av.open(str(out / "line-sweep.mp4")) as container:
        stream = container.streams.video[0]
        assert stream.codec_context.name == "h264" and stream.average_rate == 4
        frames = [frame.to_ndarray(format="rgb24") for frame in container.decode(stream)]
    assert len(frames) == 4
    job = saved_job(store)
    maps = read_maps(job)
    scale = shared_scale(maps)
    for k, frame in enumerate(frames):
        expected = shade_times(maps[k // 2].cells.flip_time.values[::-1], scale)[..., :3]
        # H.264 is lossy: each frame is its map, near enough, not the other map.
        error = np.abs(frame[:24, :32].astype(int) - expected).mean()
        other = shade_times(maps[1 - k // 2].cells.flip_time.values[::-1], scale)[..., :3]
        assert error < np.abs(frame[:24, :32].astype(int) - other).mean() / 3
        assert frame.shape[0] == 24 + 18  # the caption strip below the map
        assert (frame[26:40].sum(axis=2) < 300).any()  # its dark text


def test_sweep_video_refuses_a_two_dimensional_sweep(
    sweep_store: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["sweep-video", str(sweep_store)]) == 2
    assert "sweep-video runs across a sweep of one parameter" in capsys.readouterr().err
