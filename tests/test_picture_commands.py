"""The picture commands, run in-process through the real `dpfractal` app."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from typer.testing import CliRunner

from pipeline.cli import app
from pipeline.compute import run_job
from pipeline.config import load_job
from pipeline.pictures import open_map, read_map_info, shade_times
from pipeline.pictures.colours import PENDING_RGBA

runner = CliRunner()
COMMANDS = [
    "render",
    "pyramid",
    "zoom",
    "zoom-video",
    "verify",
    "energetics",
    "perturbation",
    "evolution",
    "dimension",
]


def invoke(*args: str):
    return runner.invoke(app, [str(a) for a in args])


@pytest.fixture(scope="module")
def store(tmp_path_factory: pytest.TempPathFactory) -> Path:
    job = load_job(
        {
            "physics": {"model": "point"},
            "flip": {"t_max": 6.0},
            "grid": {"theta1": ["-pi", "pi"], "theta2": ["-pi", "pi"], "resolution": [40, 32]},
            "store": str(tmp_path_factory.mktemp("commands") / "map.zarr"),
            "cluster": {"workers": 0},
            "zooms": {"bud": {"theta1": [1.1, 2.2], "theta2": [0.8, 1.7]}},
        }
    )
    run_job(job)
    return job.store


def size_of(path: Path) -> tuple[int, int]:
    with Image.open(path) as image:
        return image.size


def decode(path: Path) -> np.ndarray:
    with Image.open(path) as image:
        return np.asarray(image.convert("RGBA"))


@pytest.mark.parametrize("command", COMMANDS)
def test_every_command_has_help_with_an_example(command: str) -> None:
    result = invoke(command, "--help")
    assert result.exit_code == 0
    assert "Example:  dpfractal " + command in result.output


def test_render_writes_every_size_and_a_legend(store: Path, tmp_path: Path) -> None:
    result = invoke("render", store, "--out", tmp_path, "--size", 16, "--size", 30)
    assert result.exit_code == 0, result.output
    sizes = {}
    for path in tmp_path.glob("map-log-*.png"):
        sizes[path.name] = size_of(path)
    # The longer side (θ1, 40 cells) gets the size asked for; native is one pixel per cell.
    assert sizes == {
        "map-log-16x13.png": (16, 13),
        "map-log-30x24.png": (30, 24),
        "map-log-40x32.png": (40, 32),
    }
    assert (tmp_path / "map-legend-log.png").is_file()
    assert "0.00% of the cells in view are not computed" in result.output


def test_render_defaults_to_renders_beside_the_store(store: Path) -> None:
    result = invoke("render", store, "--no-native", "--size", 8, "--scheme", "heyl")
    assert result.exit_code == 0, result.output
    assert (store.parent / "renders" / "map-heyl-8x6.png").is_file()


def test_render_zoom_equals_the_window_selected_from_the_store(store: Path, tmp_path: Path) -> None:
    result = invoke("render", store, "--zoom", "bud", "--out", tmp_path)
    assert result.exit_code == 0, result.output
    (path,) = tmp_path.glob("map-bud-log-*.png")
    dataset = open_map(store)
    selected = dataset["flip_time"].sel(theta1=slice(1.1, 2.2), theta2=slice(0.8, 1.7))
    scale = read_map_info(dataset).colour_scale()
    assert np.array_equal(decode(path), shade_times(selected.values, scale)[::-1])


def test_render_explicit_window_with_pi_expressions(store: Path, tmp_path: Path) -> None:
    args = ["--theta1", "0", "pi", "--theta2", "-pi/2", "pi/2", "--out", tmp_path]
    result = invoke("render", store, *args)
    assert result.exit_code == 0, result.output
    (path,) = tmp_path.glob("map-window-*.png")
    selected = open_map(store)["flip_time"].sel(
        theta1=slice(0, np.pi), theta2=slice(-np.pi / 2, np.pi / 2)
    )
    assert decode(path).shape[:2] == selected.shape


def test_render_reports_the_fraction_not_computed(store: Path, tmp_path: Path) -> None:
    import shutil

    import zarr

    partial = tmp_path / "partial.zarr"
    shutil.copytree(store, partial)
    zarr.open_group(partial, mode="r+")["flip_time"][:8] = np.nan
    result = invoke("render", partial, "--out", tmp_path, "--size", 20)
    assert result.exit_code == 0, result.output
    assert "25.00% of the cells in view are not computed" in result.output
    grey = np.all(decode(tmp_path / "partial-log-40x32.png") == PENDING_RGBA, axis=-1)
    assert grey[-8:].all() and not grey[:-8].any()  # the low-θ2 rows, at the bottom


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["render", "{absent}"], "no such store"),
        (["render", "{store}", "--zoom", "nowhere"], "no zoom 'nowhere'"),
        (["render", "{store}", "--scheme", "rainbow"], "--scheme"),
        (["render", "{store}", "--theta1", "0", "1"], "both --theta1 and --theta2"),
        (["render", "{store}", "--theta1", "0", "x", "--theta2", "0", "1"], "angle"),
        (["evolution", "{absent}"], "no such store"),
        (["pyramid", "{absent}"], "no such store"),
        (["zoom", "{store}", "nowhere"], "no zoom 'nowhere'"),
        (["zoom", "{absent}", "bud"], "no such store"),
        (["energetics", "--model", "spring"], "--model"),
        (["energetics", "--g", "inf"], "--g: must be a finite number > 0"),
        (["perturbation", "--t-end", "inf"], "--t-end a finite number"),
        (["perturbation", "--epsilon", "0"], "--epsilon"),
        (["perturbation", "--format", "avi"], "--format: expected mp4 or gif"),
        (["evolution", "{store}", "--fps", "0"], "--fps: expected 1 to 240"),
    ],
)
def test_errors_are_one_line_and_exit_2(
    store: Path, tmp_path: Path, args: list[str], message: str
) -> None:
    filled = [a.format(store=store, absent=tmp_path / "absent.zarr") for a in args]
    result = invoke(*filled, "--out", tmp_path) if args[0] != "zoom" else invoke(*filled)
    assert result.exit_code == 2, result.output
    assert message in result.output
    assert "Traceback" not in result.output
    assert not (tmp_path / "absent.zarr").exists()


def test_zoom_computes_the_window_afresh_and_renders_it(store: Path, tmp_path: Path) -> None:
    result = invoke("zoom", store, "bud", "--resolution", 22, "--out", tmp_path)
    assert result.exit_code == 0, result.output
    zoom_store = store.parent / "map-bud-22.zarr"
    dataset = open_map(zoom_store)
    assert dataset["flip_time"].shape == (18, 22)  # rows keep the window's aspect ratio
    assert np.isfinite(dataset["flip_time"].values).any()
    info = read_map_info(dataset)
    assert info.physics.model == "point" and info.t_max == 6.0
    assert float(dataset["theta1"][0]) == pytest.approx(1.1 + 1.1 / 22 / 2)
    (path,) = tmp_path.glob("map-bud-22-log-22x18.png")
    assert np.array_equal(
        decode(path), shade_times(dataset["flip_time"].values, info.colour_scale())[::-1]
    )


def test_energetics_prints_the_boundary_and_writes_a_figure(tmp_path: Path) -> None:
    result = invoke("energetics", "--model", "rod", "--out", tmp_path)
    assert result.exit_code == 0, result.output
    assert "3 cos θ1 + cos θ2 = 2" in result.output
    assert size_of(tmp_path / "energetics-rod-second.png")[0] > 300


def _decode(path: Path) -> list[np.ndarray]:
    """Every frame of a video, decoded (RGB), in order."""
    import av

    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        assert stream.codec_context.name == "h264" and stream.codec_context.pix_fmt == "yuv420p"
        return [frame.to_ndarray(format="rgb24") for frame in container.decode(stream)]


def test_perturbation_prints_a_positive_lyapunov_estimate(tmp_path: Path) -> None:
    result = invoke("perturbation", "--frames", 5, "--t-end", 12, "--out", tmp_path)
    assert result.exit_code == 0, result.output
    rate = float(re.search(r"λ = ([0-9.e+-]+) /s", result.output).group(1))
    assert 0.05 < rate < 5
    frames = _decode(tmp_path / "perturbation-point-eps0.01.mp4")
    assert len(frames) == 5 and frames[0].shape == (320, 320, 3)
    assert all(
        np.abs(a.astype(int) - b).mean() > 0.1 for a, b in zip(frames, frames[1:], strict=False)
    )
    assert (tmp_path / "perturbation-point-eps0.01-separation.png").is_file()
    gif = invoke("perturbation", "--frames", 5, "--t-end", 12, "--out", tmp_path, "--format", "gif")
    assert gif.exit_code == 0, gif.output
    with Image.open(tmp_path / "perturbation-point-eps0.01.gif") as image:
        assert image.n_frames == 5


def test_evolution_has_the_frames_asked_for(store: Path, tmp_path: Path) -> None:
    result = invoke("evolution", store, "--frames", 7, "--out", tmp_path, "--fps", 12)
    assert result.exit_code == 0, result.output
    frames = _decode(tmp_path / "map-evolution-log.mp4")
    # The map (40 x 32) and its caption strip (18 rows), already even: written pixel for pixel.
    assert len(frames) == 7 and frames[0].shape == (32 + 18, 40, 3)
    assert np.abs(frames[0].astype(int) - frames[-1]).mean() > 1  # the map fills in
    import av

    with av.open(str(tmp_path / "map-evolution-log.mp4")) as container:
        assert container.streams.video[0].average_rate == 12
    result = invoke("evolution", store, "--frames", 7, "--out", tmp_path, "--format", "gif")
    assert result.exit_code == 0, result.output
    with Image.open(tmp_path / "map-evolution-log.gif") as gif:
        assert gif.n_frames == 7
        assert gif.size == (40, 32 + 18)  # the map and a caption strip


def test_a_programming_error_keeps_its_traceback(
    store: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # Only the errors of the exit-status table become one line; a bug is not dressed as one.
    from pipeline.cli import main
    from pipeline.cli import pictures as picture_commands

    def broken(_store: Path) -> None:
        raise ValueError("a bug, not a user error")

    monkeypatch.setattr(picture_commands, "open_store_map", broken)
    with pytest.raises(ValueError, match="a bug"):
        main(["render", str(store), "--out", str(tmp_path)])


def test_render_says_once_which_sizes_the_map_is_too_small_for(store: Path, tmp_path: Path) -> None:
    # The defaults (512, 1024 and 2048 px) on a map 40 cells across: one line, not one a size.
    result = invoke("render", store, "--out", tmp_path)
    assert result.exit_code == 0, result.output
    skipped = [line for line in result.output.splitlines() if "not drawn" in line]
    assert skipped == [
        "sizes 512, 1024 and 2048 px not drawn: the view is only 40 cells across; "
        "the native image (40 px) shows every cell"
    ]
    assert sorted(path.name for path in tmp_path.glob("map-log-*.png")) == ["map-log-40x32.png"]
    result = invoke("render", store, "--out", tmp_path, "--no-native", "--size", 64, "--size", 8)
    assert "size 64 px not drawn: the view is only 40 cells across; --native draws one pixel " in (
        result.output.replace("\n", " ")
    )
