"""The architecture, enforced: which wing may import which, no import cycles, small modules,
one name per thing, and the worker preload naming the task module.
"""

from __future__ import annotations

import ast
import importlib
from collections import defaultdict
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SOURCES = sorted([*(ROOT / "kernels").rglob("*.py"), *(ROOT / "pipeline").rglob("*.py")])

# kernels/ is pure numerics; `dataclasses` only for the frozen `Pendulum` value (no I/O).
KERNEL_IMPORTS = {"numpy", "numba", "math", "dataclasses"}

# The wings of pipeline/, and the wings each may import besides itself and kernels: imports run
# cli -> compute / explorer -> pictures / experiments -> store -> metrics -> tiling -> config
# -> kernels.
CORE = {
    "errors",
    "angles",
    "locations",
    "config_file",
    "chaos_settings",
    "cluster_settings",
    "metric_config",
    "sweep_settings",
    "config",
    "sweep_maps",
}
WINGS: dict[str, set[str]] = {
    "errors": set(),
    "angles": set(),
    "locations": set(),
    "config_file": {"errors", "locations"},
    "chaos_settings": set(),
    "cluster_settings": set(),
    "metric_config": set(),
    "sweep_settings": set(),
    "config": {
        "errors",
        "angles",
        "locations",
        "config_file",
        "chaos_settings",
        "cluster_settings",
        "metric_config",
        "sweep_settings",
    },
    "sweep_maps": {"config", "sweep_settings"},
    "tiling": CORE,
    "metrics": CORE | {"tiling"},
    "store": CORE | {"tiling", "metrics"},
    "compute": CORE | {"tiling", "metrics", "store"},
    "pictures": CORE | {"tiling", "metrics", "store"},
    "experiments": CORE,
    "explorer": CORE | {"tiling", "metrics", "store", "pictures"},
    "cli": CORE | {"tiling", "metrics", "store", "compute", "pictures", "experiments", "explorer"},
}
# Third-party packages a wing must not import: workers and the core stay free of the terminal
# and of the drawing stack; only the command line talks to the terminal.
TERMINAL = {"rich", "typer"}
DRAWING = {"xarray", "datashader", "matplotlib", "PIL", "colorcet", "bokeh"}
FORBIDDEN = defaultdict(set, {wing: TERMINAL | DRAWING for wing in WINGS}) | {
    "pictures": TERMINAL,
    "experiments": TERMINAL,
    "explorer": TERMINAL,
    "cli": set(),
}
# The one module allowed past MAX_LINES: the SIMD lane loop reads best as one piece (its state
# layout, the vectorized sweep and the scalar retire/refill sweep share offsets).
MAX_LINES = 300
LONG_MODULES: set[str] = set()
# Names that every command module defines on purpose (the list of its commands).
SHARED_NAMES = {"COMMANDS"}


def _module(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {_module(path): path for path in SOURCES}


def _imports(path: Path) -> list[tuple[int, str]]:
    """(line, module) for every import in a file, at any depth, as absolute module names."""
    package = _module(path) if path.name == "__init__.py" else _module(path).rpartition(".")[0]
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, *([base] if base else [])])
            for alias in node.names:
                # `from pipeline.store import backend` imports a module; else the package.
                found.append(
                    (node.lineno, sub if (sub := f"{base}.{alias.name}") in MODULES else base)
                )
    return found


def _wing(module: str) -> str:
    return module.split(".")[1] if module.count(".") else ""


@pytest.mark.parametrize(
    "path", [p for p in SOURCES if _module(p).startswith("kernels")], ids=_module
)
def test_kernels_import_only_numerics(path: Path) -> None:
    for line, name in _imports(path):
        root = name.split(".")[0]
        assert root == "kernels" or root in KERNEL_IMPORTS, f"{_module(path)}:{line} imports {name}"


@pytest.mark.parametrize(
    "path", [p for p in SOURCES if _module(p).startswith("pipeline.")], ids=_module
)
def test_each_wing_imports_only_the_wings_below_it(path: Path) -> None:
    module = _module(path)
    wing = _wing(module)
    assert wing in WINGS, f"{module} is in no wing of tests/test_layering.py's table"
    for line, name in _imports(path):
        root = name.split(".")[0]
        if root == "pipeline":
            target = _wing(name)
            assert target == wing or target in WINGS[wing], f"{module}:{line} imports {name}"
        assert root not in FORBIDDEN[wing], f"{module}:{line} imports {root}"


def test_no_import_cycles() -> None:
    graph = {
        module: {name for _, name in _imports(path) if name in MODULES and name != module}
        for module, path in MODULES.items()
    }
    state: dict[str, str] = {}

    def visit(module: str, trail: list[str]) -> None:
        state[module] = "open"
        for target in sorted(graph[module]):
            if state.get(target) == "open":
                cycle = trail[trail.index(target) :] + [target] if target in trail else [target]
                raise AssertionError("import cycle: " + " -> ".join(cycle))
            if target not in state:
                visit(target, [*trail, target])
        state[module] = "done"

    for module in sorted(graph):
        if module not in state:
            visit(module, [module])


@pytest.mark.parametrize("path", SOURCES, ids=_module)
def test_modules_stay_small(path: Path) -> None:
    lines = len(path.read_text().splitlines())
    if _module(path) not in LONG_MODULES:
        assert lines <= MAX_LINES, f"{_module(path)} has {lines} lines"


def test_one_name_per_thing() -> None:
    # A public class or function is defined in one module only; none shadows rich's.
    where: dict[str, list[str]] = defaultdict(list)
    for module, path in MODULES.items():
        for node in ast.parse(path.read_text()).body:
            if isinstance(node, ast.FunctionDef | ast.ClassDef) and not node.name.startswith("_"):
                where[node.name].append(module)
            elif isinstance(node, ast.Assign):
                for target in node.targets:
                    if isinstance(target, ast.Name) and target.id[0].isupper():
                        where[target.id].append(module)
    repeated = {name: mods for name, mods in where.items() if len(mods) > 1}
    assert set(repeated) <= SHARED_NAMES, repeated
    assert not {"Progress", "Task", "Console"} & set(where)


def test_every_wing_says_what_it_is_for() -> None:
    for module, path in MODULES.items():
        if path.name == "__init__.py":
            assert ast.get_docstring(ast.parse(path.read_text())), f"{module} has no docstring"


def test_the_worker_preload_names_the_task_module() -> None:
    from pipeline.compute import compute_task
    from pipeline.compute.cluster import local_cluster
    from pipeline.compute.tasks import PRELOAD

    assert importlib.import_module(PRELOAD).compute_task is compute_task
    assert "preload=[PRELOAD]" in Path(local_cluster.__code__.co_filename).read_text()
