"""Job configs: angle parsing, validation messages, store paths and the result hash."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pytest
import yaml
from conftest import tiny_config
from hypothesis import given
from hypothesis import strategies as st
from pydantic import ValidationError

import kernels
from pipeline.config import ConfigError, load_job, parse_angle

BAD_CONFIGS = Path(__file__).with_name("bad_configs")


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("pi", math.pi),
        ("-pi", -math.pi),
        ("pi/2", math.pi / 2),
        ("-pi/2", -math.pi / 2),
        ("2*pi", 2 * math.pi),
        ("3*pi/4", 3 * math.pi / 4),
        (" 0.5 * pi ", 0.5 * math.pi),
        ("1.25", 1.25),
        (-2, -2.0),
        (0.75, 0.75),
    ],
)
def test_parse_angle(text: str | float, expected: float) -> None:
    assert parse_angle(text) == expected


@pytest.mark.parametrize("text", ["__import__('os')", "pi*2*2", "tau", "pi/0", "nan", True, None])
def test_parse_angle_rejects(text: object) -> None:
    with pytest.raises(ValueError):
        parse_angle(text)


@given(st.integers(1, 99), st.integers(1, 99), st.booleans())
def test_parse_angle_pi_fractions(coefficient: int, divisor: int, negative: bool) -> None:
    text = f"{'-' if negative else ''}{coefficient}*pi/{divisor}"
    expected = coefficient * math.pi / divisor
    assert parse_angle(text) == (-expected if negative else expected)


def test_store_resolves_against_the_config_folder(tmp_path: Path) -> None:
    folder = tmp_path / "configs"
    folder.mkdir()
    path = folder / "job.yaml"
    path.write_text(yaml.safe_dump(tiny_config(store="../out/job.zarr")))
    assert load_job(path).store == tmp_path / "out" / "job.zarr"
    assert load_job(tiny_config(store="a.zarr"), base_dir=folder).store == folder / "a.zarr"
    as_path = tiny_config(store="x") | {"store": Path("b.zarr")}
    assert load_job(as_path, base_dir=folder).store == folder / "b.zarr"


def test_job_is_frozen(tmp_path: Path) -> None:
    job = load_job(tiny_config(tmp_path / "s.zarr"))
    with pytest.raises(ValidationError):
        job.flip.t_max = 4.0  # type: ignore[misc]


def test_hash_ignores_execution_settings(tmp_path: Path) -> None:
    base = load_job(tiny_config(tmp_path / "a.zarr"))
    same = [
        tiny_config(tmp_path / "b.zarr"),
        tiny_config(tmp_path / "a.zarr") | {"cluster": {"scheduler": "tcp://127.0.0.1:8786"}},
        tiny_config(tmp_path / "a.zarr", grid={"tile": [4, 16]}),
        tiny_config(tmp_path / "a.zarr", zooms={"z": {"theta1": [0, 1], "theta2": [0, 1]}}),
        tiny_config(tmp_path / "a.zarr", physics={"mass2": 1.0, "length2": 1.0}),
        tiny_config(tmp_path / "a.zarr", flip={"angle": math.pi}),
    ]
    for config in same:
        assert load_job(config).result_hash() == base.result_hash(), config


def test_hash_follows_result_settings(tmp_path: Path) -> None:
    base = load_job(tiny_config(tmp_path / "a.zarr")).result_hash()
    different = [
        tiny_config(tmp_path / "a.zarr", flip={"t_max": 3.5}),
        tiny_config(tmp_path / "a.zarr", flip={"pendulum": "either"}),
        tiny_config(tmp_path / "a.zarr", flip={"angle": "2*pi"}),
        tiny_config(tmp_path / "a.zarr", physics={"model": "rod"}),
        tiny_config(tmp_path / "a.zarr", physics={"mass2": 2.0}),
        tiny_config(tmp_path / "a.zarr", grid={"resolution": [32, 33]}),
        tiny_config(tmp_path / "a.zarr", grid={"theta1": [-1, 1]}),
        tiny_config(tmp_path / "a.zarr", integrator={"rtol": 1e-10}),
    ]
    hashes = {load_job(config).result_hash() for config in different}
    assert base not in hashes and len(hashes) == len(different)


def test_default_tolerances_are_part_of_the_result(tmp_path: Path) -> None:
    # The kernel's default written out explicitly is the same job as leaving it unset.
    default = kernels.default_tolerance("second")
    implicit = load_job(tiny_config(tmp_path / "a.zarr"))
    explicit = load_job(tiny_config(tmp_path / "a.zarr", integrator={"rtol": default}))
    assert implicit.result_hash() == explicit.result_hash()
    assert implicit.result_spec()["integrator"] == {"rtol": default, "atol": default}


def test_kernel_keywords(tmp_path: Path) -> None:
    job = load_job(tiny_config(tmp_path / "a.zarr", integrator={"rtol": 1e-9}))
    seed = kernels.Pendulum(model="point", g=9.81, length=1.0, mass=1.0)
    assert job.kernel_kwargs() == {
        "physics": seed,
        "t_max": 3.0,
        "pendulum": "second",
        "flip_angle": math.pi,
        "rtol": 1e-9,
        "atol": kernels.default_tolerance("second"),  # unset: the kernel's default, written out
    }
    assert job.island_kwargs() == {"physics": seed, "pendulum": "second"}


def test_physics_becomes_one_kernel_value(tmp_path: Path) -> None:
    physics = {"model": "rod", "g": 1.0, "length": 2.0, "mass": 3.0, "mass2": 0.5}
    job = load_job(tiny_config(tmp_path / "a.zarr", physics=physics))
    assert job.physics.pendulum() == kernels.Pendulum(**physics)
    assert job.physics.pendulum().arm2 == (2.0, 0.5)


def test_tile_forms(tmp_path: Path) -> None:
    square = load_job(tiny_config(tmp_path / "a.zarr", grid={"tile": 16}))
    assert square.grid.tile == (16, 16)
    grid = {"resolution": [40, 20], "tile": [8, 64]}
    wide = load_job(tiny_config(tmp_path / "a.zarr", grid=grid))
    assert wide.grid.tile_shape == (20, 8)  # (rows along theta2, columns along theta1), clipped


def test_shipped_configs_load() -> None:
    for path in Path(__file__).parents[1].joinpath("configs").glob("*.yaml"):
        load_job(path)


def _corpus() -> list[Path]:
    return sorted(BAD_CONFIGS.glob("*.yaml"))


def expected_message(path: Path) -> str:
    """The fragment a bad config's error must contain, from its `# expect: ...` first line."""
    first = path.read_bytes().split(b"\n")[0].decode()  # some of the corpus is not UTF-8
    assert first.startswith("# expect: "), path
    return first.removeprefix("# expect: ")


def test_corpus_is_big_enough() -> None:
    assert len(_corpus()) >= 20


@pytest.mark.parametrize("path", _corpus(), ids=lambda p: p.stem)
def test_bad_config_message(path: Path) -> None:
    with pytest.raises(ConfigError) as error:
        load_job(path)
    assert expected_message(path) in str(error.value)


def test_metrics_default_to_flip_time_and_leave_the_hash_as_it_was(tmp_path: Path) -> None:
    implicit = load_job(tiny_config(tmp_path / "a.zarr"))
    explicit = load_job(tiny_config(tmp_path / "a.zarr") | {"metrics": ["flip_time"]})
    assert implicit.metrics == explicit.metrics == ("flip_time",)
    # A flip-time-only job hashes what it hashed before jobs could choose metrics.
    assert "metrics" not in implicit.result_spec()
    assert implicit.result_hash() == explicit.result_hash()


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (
            lambda c: c | {"grid": {**c["grid"], "resolutoin": c["grid"].pop("resolution")}},
            "grid.resolutoin: unknown key; did you mean resolution?",
        ),
        (
            lambda c: c | {"clutser": c.pop("cluster")},
            "clutser: unknown key; did you mean cluster?",
        ),
        (
            lambda c: c | {"zooms": {"bud": {"theta1": [0, 1], "theta3": [0, 1]}}},
            "zooms.bud.theta3: unknown key; did you mean theta2?",
        ),
        (
            lambda c: c | {"physics": c["physics"] | {"gravity": 9.8}},
            "physics.gravity: unknown key (known: model, g, length, mass, mass2, length2)",
        ),
    ],
)
def test_an_unknown_key_suggests_the_known_key_it_resembles(
    tmp_path: Path, change: Any, message: str
) -> None:
    # One line: the "is required" of the key that was misspelt is the same mistake.
    with pytest.raises(ConfigError) as error:
        load_job(change(tiny_config(tmp_path / "a.zarr")))
    assert str(error.value) == message


def test_workers_default_to_auto_and_take_auto_or_a_count(tmp_path: Path) -> None:
    config = tiny_config(tmp_path / "a.zarr")
    del config["cluster"]
    assert load_job(config).cluster.workers == "auto"
    for workers in ("auto", 0, 3):
        assert load_job(config | {"cluster": {"workers": workers}}).cluster.workers == workers
    # An execution setting: the hash is the same whatever it says.
    hashes = {load_job(config | {"cluster": {"workers": w}}).result_hash() for w in ("auto", 2)}
    assert len(hashes) == 1
