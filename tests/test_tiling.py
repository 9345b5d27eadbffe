"""Tiling invariants: tiles partition the grid, mirror pairs are exact, pending = plan - done."""

from __future__ import annotations

import math

import numpy as np
from conftest import tiny_config
from hypothesis import given, settings
from hypothesis import strategies as st

import kernels
from pipeline.config import Grid, load_job
from pipeline.tiling import (
    centres,
    is_symmetric,
    lost_symmetry,
    mirror_of,
    nearest_divisors,
    pending_tiles,
    plan_tasks,
    plan_tiles,
)


@st.composite
def grids(draw: st.DrawFn, symmetric: bool | None = None) -> Grid:
    n1, n2 = draw(st.integers(1, 40)), draw(st.integers(1, 40))
    t1, t2 = draw(st.integers(1, 45)), draw(st.integers(1, 45))
    if symmetric is None:
        symmetric = draw(st.booleans())
    if symmetric:
        half1 = draw(st.floats(0.1, math.pi))
        half2 = draw(st.floats(0.1, math.pi))
        windows = ((-half1, half1), (-half2, half2))
    else:
        low1, low2 = draw(st.floats(-3.0, 2.0)), draw(st.floats(-3.0, 2.0))
        windows = ((low1, low1 + 1.0), (low2, low2 + 0.5))
    config = tiny_config("x.zarr")["grid"] | {
        "theta1": list(windows[0]),
        "theta2": list(windows[1]),
        "resolution": [n1, n2],
        "tile": [t1, t2],
    }
    return Grid.model_validate(config)


@given(grids())
def test_tiles_partition_the_grid(grid: Grid) -> None:
    cover = np.zeros(grid.shape, dtype=int)
    for tile in plan_tiles(grid):
        assert 0 < tile.shape[0] <= grid.tile_shape[0] and 0 < tile.shape[1] <= grid.tile_shape[1]
        cover[tile.rows, tile.cols] += 1
    assert (cover == 1).all()


@given(grids())
def test_tile_centres_equal_untiled_centres(grid: Grid) -> None:
    n_rows, n_cols = grid.shape
    whole = centres(grid.theta1, n_cols)
    for tile in plan_tiles(grid):
        part = centres(grid.theta1, n_cols, tile.col_start, tile.col_stop)
        assert part.tobytes() == whole[tile.cols].tobytes()


def test_centres_are_cell_centres() -> None:
    np.testing.assert_allclose(centres((0.0, 1.0), 4), [0.125, 0.375, 0.625, 0.875], rtol=0)
    np.testing.assert_allclose(
        centres((-math.pi, math.pi), 7), -math.pi + (np.arange(7) + 0.5) * 2 * math.pi / 7
    )


@given(st.floats(1e-3, math.pi), st.integers(1, 5000))
def test_mirror_centres_exact(half: float, n: int) -> None:
    values = centres((-half, half), n)
    assert (values == -values[::-1]).all()


# No deadline: a large drawn grid plans in a few hundred ms on a busy machine.
@settings(deadline=None)
@given(grids(symmetric=True))
def test_mirror_pairs_are_true_mirrors(grid: Grid) -> None:
    if not is_symmetric(grid):
        return
    n_rows, n_cols = grid.shape
    theta1, theta2 = centres(grid.theta1, n_cols), centres(grid.theta2, n_rows)
    plan = plan_tiles(grid)
    for tile in plan:
        mirror = mirror_of(tile, grid)
        assert mirror in plan and mirror_of(mirror, grid) == tile
        assert (theta1[mirror.cols] == -theta1[tile.cols][::-1]).all()
        assert (theta2[mirror.rows] == -theta2[tile.rows][::-1]).all()


@settings(max_examples=50)
@given(grids(), st.data())
def test_tasks_cover_pending_tiles_once(grid: Grid, data: st.DataObject) -> None:
    plan = plan_tiles(grid)
    done = data.draw(st.lists(st.sampled_from(plan), unique=True))
    pending = pending_tiles(plan, done)
    assert set(pending) == set(plan) - set(done) and len(pending) == len(set(pending))
    assert [t for t in plan if t in set(pending)] == pending  # plan order kept
    tasks = plan_tasks(grid, pending)
    written = [t.tile for t in tasks] + [t.mirror for t in tasks if t.mirror is not None]
    assert sorted(written) == sorted(pending)
    for task in tasks:
        if task.mirror is not None:
            assert is_symmetric(grid) and task.mirror == mirror_of(task.tile, grid)
    assert [t.cost for t in tasks] == sorted((t.cost for t in tasks), reverse=True)


def test_symmetric_window_computes_half() -> None:
    job = load_job(tiny_config("x.zarr", grid={"resolution": [32, 24], "tile": 8}))
    tasks = plan_tasks(job.grid, plan_tiles(job.grid))
    assert len(tasks) == 6 and all(task.mirror is not None for task in tasks)
    odd = load_job(tiny_config("x.zarr", grid={"resolution": [24, 24], "tile": 8}))
    tasks = plan_tasks(odd.grid, plan_tiles(odd.grid))
    # 3 x 3 tiles: four pairs and the centre tile, which is its own mirror.
    assert len(tasks) == 5 and sum(task.mirror is None for task in tasks) == 1


def test_expensive_tiles_first() -> None:
    job = load_job(tiny_config("x.zarr", grid={"resolution": [64, 64], "tile": 16}))
    never_flips = lambda a, b: kernels.never_flips(a, b, **job.island_kwargs())  # noqa: E731
    tasks = plan_tasks(job.grid, plan_tiles(job.grid), never_flips)
    # The centre tiles lie mostly in the energy island (no integration): cheapest, so last.
    assert {(t.tile.row, t.tile.col) for t in tasks[-2:]} == {(1, 1), (1, 2)}
    assert tasks[-1].cost < 0.2 * tasks[0].cost
    assert tasks[0].cost == 256.0  # the outer columns hold no island cell


def test_lost_symmetry_names_tile_sizes_that_divide() -> None:
    grid = Grid.model_validate(
        tiny_config("x.zarr")["grid"] | {"resolution": [3162, 3162], "tile": 256}
    )
    assert not is_symmetric(grid)
    note = lost_symmetry(grid)
    assert note is not None
    assert "tile 256 does not divide the 3162 cells along theta1 (try 186 or 527)" in note
    assert "along theta2 (try 186 or 527)" in note and "every tile is computed" in note
    assert nearest_divisors(3162, 256) == [186, 527]
    assert nearest_divisors(7, 1) == [7] and nearest_divisors(12, 12) == [6]


@given(grids())
def test_lost_symmetry_only_for_centred_windows_that_lose_pairing(grid: Grid) -> None:
    centred = all(low == -high for low, high in (grid.theta1, grid.theta2))
    assert (lost_symmetry(grid) is not None) == (centred and not is_symmetric(grid))
    for n, size in zip(grid.shape, grid.tile_shape, strict=True):
        for divisor in nearest_divisors(n, size):
            assert n % divisor == 0 and divisor != size
