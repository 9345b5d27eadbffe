"""The seed's experiments: energetics figure, perturbation fit and animation, evolution frames."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import kernels
from pipeline.experiments import (
    diverge,
    fit_growth_rate,
    island_equation,
    plot_divergence,
    plot_energetics,
    state_separation,
    write_swing_gif,
)
from pipeline.pictures import (
    Frame,
    aggregate_map,
    evolution_frames,
    open_map,
    read_map_info,
    write_gif,
)
from pipeline.pictures.colours import NO_FLIP_RGBA, ColourScale, shade_classes

POINT = kernels.Pendulum(model="point", g=9.81, length=1.0, mass=1.0)


def frames_of(path: Path) -> list[np.ndarray]:
    with Image.open(path) as gif:
        frames = []
        for k in range(gif.n_frames):
            gif.seek(k)
            frames.append(np.asarray(gif.convert("RGB")))
    return frames


@pytest.mark.parametrize(
    ("model", "pendulum", "equation"),
    [
        ("point", "second", "2 cos θ1 + cos θ2 = 1"),
        ("rod", "second", "3 cos θ1 + cos θ2 = 2"),
        ("point", "first", "2 cos θ1 + cos θ2 = -1"),
    ],
)
def test_island_equations_are_the_seeds_and_heyls(model: str, pendulum: str, equation: str):
    assert island_equation(kernels.Pendulum(model=model), pendulum) == equation


def test_energetics_figure_is_a_png(tmp_path: Path) -> None:
    path = plot_energetics(POINT, tmp_path / "energetics.png", n=101)
    with Image.open(path) as image:
        assert image.size == (640, 520)


def test_growth_rate_fit_recovers_an_exponential_before_saturation() -> None:
    times = np.linspace(0, 20, 2001)
    separation = np.minimum(1e-3 * np.exp(0.7 * times) * (1 + 0.3 * np.sin(9 * times)), 3.0)
    rate, _, (t0, t1) = fit_growth_rate(times, separation, saturation=1.0)
    assert rate == pytest.approx(0.7, rel=0.05)
    assert t1 <= math.log(1.0 / 1e-3 / 0.7) / 0.7 + 0.5  # stops where saturation starts
    assert 0 < t0 < t1


def test_state_separation_scales_rates_by_the_time_unit() -> None:
    a = np.zeros(4)
    assert state_separation(a, np.array([0.0, 0.0, 2.0, 0.0]), 0.5) == pytest.approx(1.0)
    assert state_separation(a, np.array([0.3, 0.4, 0.0, 0.0]), 0.5) == pytest.approx(0.5)


def test_nearby_pendulums_at_half_pi_diverge_exponentially(tmp_path: Path) -> None:
    divergence = diverge(POINT, epsilon=0.01, t_end=12.0)
    assert divergence.separation[0] == pytest.approx(0.01)
    assert 0.05 < divergence.growth_rate < 5  # 1/s: chaotic, and of the order of 1/√(l/g)
    path = plot_divergence(divergence, POINT, tmp_path / "separation.png")
    with Image.open(path) as image:
        assert image.size == (640, 400)


def test_swing_gif_has_the_frames_asked_for_and_starts_horizontal(tmp_path: Path) -> None:
    path = write_swing_gif(POINT, tmp_path / "swing.gif", t_end=2.0, frames=9, size=200)
    frames = frames_of(path)
    assert len(frames) == 9 and frames[0].shape == (200, 200, 3)
    # At t = 0 both arms point right from the pivot (θ1 = θ2 = π/2): the row through the
    # pivot is coloured right of it and white left of it.
    row = frames[0][100]
    assert np.all(row[10:90] > 240)
    assert np.mean(np.any(row[105:190] < 200, axis=-1)) > 0.9


@pytest.fixture(scope="module")
def store(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from pipeline.compute import run_job
    from pipeline.config import load_job

    job = load_job(
        {
            "physics": {"model": "point", "g": 9.81, "length": 1.0, "mass": 1.0},
            "flip": {"t_max": 6.0},
            "grid": {"theta1": ["-pi", "pi"], "theta2": ["-pi", "pi"], "resolution": [32, 32]},
            "store": str(tmp_path_factory.mktemp("experiments") / "map.zarr"),
            "cluster": {"workers": 0},
        }
    )
    run_job(job)
    return job.store


def test_evolution_frame_k_shows_exactly_the_cells_flipped_by_t_k(store: Path, tmp_path: Path):
    dataset = open_map(store)
    info = read_map_info(dataset)
    scale = info.colour_scale()
    classes, u = aggregate_map(dataset["flip_time"], Frame(info.extent, 32, 32), scale)
    horizons = [1.0, 2.0, 4.0, 6.0]
    frames = evolution_frames(classes, u, scale, horizons)
    flip_time = dataset["flip_time"].values
    for frame, horizon in zip(frames, horizons, strict=True):
        coloured = ~np.all(frame == NO_FLIP_RGBA, axis=-1)
        assert np.array_equal(coloured, flip_time <= horizon)
    path = write_gif([f[::-1] for f in frames], tmp_path / "evolution.gif", ["a", "b", "c", "d"])
    decoded = frames_of(path)
    assert len(decoded) == 4
    for image, horizon in zip(decoded, horizons, strict=True):
        coloured = image[:32].sum(axis=-1)[::-1] > 40  # map rows, θ2 ascending
        assert np.array_equal(coloured, flip_time <= horizon)


def test_evolution_uses_the_same_colours_as_the_still_render(store: Path) -> None:
    dataset = open_map(store)
    info = read_map_info(dataset)
    scale = ColourScale(span=(0.3, 6.0))
    classes, u = aggregate_map(dataset["flip_time"], Frame(info.extent, 32, 32), scale)
    (last,) = evolution_frames(classes, u, scale, [info.t_max])
    assert np.array_equal(last, shade_classes(classes, u, scale))


def test_an_odd_sized_video_is_padded_not_resampled(tmp_path: Path) -> None:
    import av

    from pipeline.pictures import write_mp4

    rng = np.random.default_rng(0)
    frames = [np.full((31, 45, 3), 40 * k, dtype=np.uint8) for k in range(1, 5)]
    frames[2][10:20, 10:30] = rng.integers(0, 255, (10, 20, 3), dtype=np.uint8)
    path = write_mp4(frames, tmp_path / "odd.mp4", fps=30)
    with av.open(str(path)) as container:
        decoded = [f.to_ndarray(format="rgb24") for f in container.decode(video=0)]
        assert container.streams.video[0].average_rate == 30
    assert len(decoded) == 4 and decoded[0].shape == (32, 46, 3)
    # Flat frames come back flat (no scaling blur) away from the black padding's edge.
    for k, frame in enumerate(decoded):
        if k != 2:
            error = np.abs(frame[:30, :44].astype(int) - 40 * (k + 1))
            assert error.max() <= 8 and error.mean() <= 2  # H.264 is lossy, not blurred
        assert frame[31:, :].max() <= 20 and frame[:, 45:].max() <= 20
    with pytest.raises(ValueError, match="same size"):
        write_mp4([frames[0], frames[0][:30]], tmp_path / "mixed.mp4")
