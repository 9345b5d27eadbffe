"""The certainty layer: which cells a shifted start or a looser tolerance changes."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml
import zarr
from conftest import chunk_bytes, tiny_config

import kernels
from pipeline.cli import main
from pipeline.compute import verify_job
from pipeline.compute.tasks import compute_tile
from pipeline.config import ConfigError, load_job
from pipeline.metrics import (
    CERTAINTY,
    FLAG_ENERGY,
    FLAG_INTEGRATION,
    FLAG_START,
    LAST_STATES,
    job_metrics,
    shifted_starts,
    skip_mask,
)
from pipeline.metrics.certainty import changed, energy_error
from pipeline.store import store_arrays
from pipeline.store.backend import job_store
from pipeline.store.layout import read_attributes
from pipeline.tiling import plan_tiles, tile_centres

SETTINGS = {"epsilon": 1e-2, "loose_factor": 1000.0}
FLIP = {"t_max": 10.0}


def _job(tmp_path: Path, name: str = "c", **sections):
    sections.setdefault("metrics", ["flip_time", "certainty"])
    sections.setdefault("certainty", SETTINGS)
    sections.setdefault("flip", FLIP)
    return load_job(tiny_config(tmp_path / f"{name}.zarr", **sections))


def _run(job) -> Path:
    config = job.store.with_suffix(".yaml")
    config.write_text(yaml.safe_dump(job.model_dump(mode="json") | {"store": job.store.name}))
    assert main(["run", str(config)]) == 0
    return job.store


def test_the_shift_is_epsilon_along_the_diagonal_and_mirrors_exactly() -> None:
    rng = np.random.default_rng(2)
    a, b = rng.uniform(-math.pi, math.pi, (2, 1000))
    a[:3], b[:3] = [0.5, 0.0, -0.25], [-0.5, 0.0, 0.25]  # the anti-diagonal and the origin
    ma, mb = shifted_starts(a, b, 1e-6)
    np.testing.assert_allclose(np.hypot(ma - a, mb - b), 1e-6, rtol=1e-6)
    np.testing.assert_allclose(ma - a, mb - b, rtol=0, atol=1e-15)  # along (1, 1)
    na, nb = shifted_starts(-a, -b, 1e-6)
    # The mirror start moves to the mirror point (the origin, its own mirror, moves along +).
    np.testing.assert_array_equal(np.delete(na, 1), -np.delete(ma, 1))
    np.testing.assert_array_equal(np.delete(nb, 1), -np.delete(mb, 1))


def test_a_change_is_a_new_verdict_or_a_time_beyond_the_tolerance() -> None:
    first = np.array([1.0, 1.0, math.inf, math.inf, 2.0, 2.0])
    other = np.array([1.005, 1.02, math.inf, 3.0, math.inf, 2.0])
    assert changed(first, other, 0.01).tolist() == [False, True, False, True, True, False]


def test_flags_are_the_kernel_at_the_shifted_start_and_the_looser_tolerance(
    tmp_path: Path,
) -> None:
    job = _job(tmp_path, grid={"resolution": [24, 24], "tile": 24})
    tile = plan_tiles(job.grid)[0]
    values = compute_tile(job, tile, job_metrics(job))
    theta1, theta2 = tile_centres(job.grid, tile)
    kwargs = job.kernel_kwargs()
    base = kernels.flip_times(theta1, theta2, **kwargs)
    moved = kernels.flip_times(*shifted_starts(theta1, theta2, 1e-2), **kwargs)
    loose = {key: kwargs[key] * 1000.0 for key in ("rtol", "atol")}
    looser = kernels.flip_times(theta1, theta2, **(kwargs | loose))
    flags = values["certainty"].ravel()
    np.testing.assert_array_equal((flags & FLAG_START) != 0, changed(base, moved, 0.01))
    np.testing.assert_array_equal((flags & FLAG_INTEGRATION) != 0, changed(base, looser, 0.01))
    assert (flags & FLAG_START).any() and not (flags & FLAG_START).all()


def test_island_cells_cost_nothing_unless_the_shifted_start_leaves_the_island(
    tmp_path: Path,
) -> None:
    job = _job(tmp_path, certainty={"epsilon": 0.05})
    physics = job.physics.pendulum()
    # Just inside the island's edge, on the side the shift points to, and deep inside it.
    edge = math.acos(1 - 2 * math.cos(0.3))  # the island boundary at theta1 = 0.3
    theta1, theta2 = np.array([0.3, 0.1]), np.array([edge - 0.01, 0.2])
    assert kernels.never_flips(theta1, theta2, physics).all()
    moved = shifted_starts(theta1, theta2, 0.05)
    assert kernels.never_flips(*moved, physics).tolist() == [False, True]
    assert CERTAINTY.skip(job, theta1, theta2).tolist() == [False, True]
    assert skip_mask(job, job_metrics(job))(theta1, theta2).tolist() == [False, True]
    given = {
        "flip_time": np.full(2, math.inf),
        LAST_STATES: np.full((2, len(kernels.STATE_FIELDS)), math.nan),
    }
    flags = CERTAINTY.compute(job, theta1, theta2, given)["certainty"]
    shifted = kernels.flip_times(*moved, **job.kernel_kwargs())
    assert flags.tolist() == [FLAG_START * bool(np.isfinite(shifted[0])), 0]


def test_the_energy_flag_reads_the_main_integrations_last_state(tmp_path: Path) -> None:
    # At the map's tolerance no cell comes near the bound; at a tolerance 1e5 times looser
    # (rtol 5e-5) some do, and exactly those are flagged.
    for integrator, some in (({}, False), ({"rtol": 5e-5, "atol": 5e-5}, True)):
        job = _job(tmp_path, integrator=integrator, grid={"resolution": [24, 24], "tile": 24})
        tile = plan_tiles(job.grid)[0]
        theta1, theta2 = tile_centres(job.grid, tile)
        flip_time, states = kernels.flip_times(
            theta1, theta2, **job.kernel_kwargs(), with_states=True
        )
        error = energy_error(theta1, theta2, states, job.physics.pendulum())
        flags = compute_tile(job, tile, job_metrics(job))["certainty"].ravel()
        with np.errstate(invalid="ignore"):
            np.testing.assert_array_equal((flags & FLAG_ENERGY) != 0, error > 1e-6)
        assert bool((flags & FLAG_ENERGY).any()) == some
        assert np.isnan(error[kernels.never_flips(theta1, theta2)]).all()
    # Energy is H = T + V of the state: a state at rest where it started has no error.
    cos_sin = (np.cos(1.0), np.sin(1.0), np.cos(2.0), np.sin(2.0))
    start = np.array([[0.0, 0.1, 1.0, 2.0, 0.0, 0.0, 0.0, 0.0, *cos_sin]])
    assert energy_error(np.array([1.0]), np.array([2.0]), start, kernels.Pendulum()) == [0.0]


def test_a_default_job_keeps_its_hash_and_its_chunk_bytes(tmp_path: Path) -> None:
    plain = load_job(tiny_config(tmp_path / "plain.zarr", flip=FLIP))
    ignored = load_job(tiny_config(tmp_path / "plain.zarr", flip=FLIP, certainty=SETTINGS))
    assert ignored.result_hash() == plain.result_hash()  # settings of a metric not chosen
    assert "certainty" not in plain.saved_config() and "certainty" not in plain.result_spec()
    layered = _job(tmp_path)
    assert layered.result_hash() != plain.result_hash()
    other = _job(tmp_path, certainty={"epsilon": 1e-4})
    assert other.result_hash() != layered.result_hash()
    with_layer, without = chunk_bytes(_run(layered)), chunk_bytes(_run(plain))
    # The layer changes nothing of the other arrays, chunk for chunk.
    assert any(key.startswith("certainty/") for key in with_layer)
    assert {k: v for k, v in with_layer.items() if not k.startswith("certainty/")} == without
    assert {key.split("/")[0] for key in without} >= {"flip_time", "status"}


def test_the_store_holds_the_flags_their_meanings_and_epsilon(tmp_path: Path) -> None:
    job = _job(tmp_path)
    store = _run(job)
    array = zarr.open_array(store, path="certainty", mode="r")
    assert array.dtype == np.uint8 and array.shape == (32, 32)
    assert array.attrs["flag_masks"] == [1, 2, 4]
    assert array.attrs["flag_meanings"].split() == [
        "start-sensitive",
        "integration-limited",
        "energy_error_over_the_bound",
    ]
    attributes = read_attributes(job_store(job))
    assert attributes["result_spec"]["certainty"]["epsilon"] == 1e-2
    names = [spec.name for spec in store_arrays(job)]
    assert names[0] == "certainty" and names[-1] == "status"  # the layer before the marker
    flags = np.asarray(array[:])
    assert set(np.unique(flags)) <= {0, 1, 2, 3} and (flags & FLAG_START).any()
    # Mirrored tiles were written from their partners; a fresh computation of every tile
    # gives the same bytes (the shift is mirror-covariant).
    report = verify_job(job, recompute=1.0, seed=1)
    assert not report.damaged and report.recomputed == len(plan_tiles(job.grid))


def test_bad_certainty_settings_name_the_field(tmp_path: Path) -> None:
    for settings, field in (
        ({"epsilon": 0.0}, "certainty.epsilon"),
        ({"loose_factor": 0.5}, "certainty.loose_factor"),
        ({"spread": 1}, "certainty.spread"),
    ):
        with pytest.raises(ConfigError, match=field):
            _job(tmp_path, certainty=settings)


def test_render_certainty_greys_exactly_the_flagged_cells(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from PIL import Image

    from pipeline.pictures import read_map_info, shade_times
    from pipeline.pictures.colours import grey_flagged
    from pipeline.pictures.maps import open_map

    store = _run(_job(tmp_path))
    assert main(["render", str(store), "--size", "16", "--certainty", "--out", str(tmp_path)]) == 0
    dataset = open_map(store)
    scale = read_map_info(dataset).colour_scale()
    flags = np.asarray(dataset["certainty"].values)
    plain = shade_times(np.asarray(dataset["flip_time"].values), scale)
    expected = grey_flagged(plain, (flags != 0).astype(float))[::-1]  # rows top down
    with Image.open(tmp_path / "c-certainty-log-32x32.png") as image:
        native = np.asarray(image.convert("RGBA"))
    np.testing.assert_array_equal(native, expected)
    assert (native != plain[::-1]).any(axis=2).sum() == (flags != 0).sum()
    assert (tmp_path / "c-certainty-log-16x16.png").exists()
    plain_store = _run(load_job(tiny_config(tmp_path / "plain.zarr", flip=FLIP)))
    capsys.readouterr()
    assert main(["render", str(plain_store), "--certainty"]) == 2
    err = capsys.readouterr().err.strip()
    assert "holds no certainty layer" in err and len(err.splitlines()) == 1
