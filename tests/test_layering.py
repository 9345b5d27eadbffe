"""The dependency rule: kernels/ imports only numpy, numba, math and itself."""

import ast
from pathlib import Path

import pytest

KERNELS = Path(__file__).resolve().parents[1] / "kernels"
ALLOWED = {"numpy", "numba", "math"}


@pytest.mark.parametrize("path", sorted(KERNELS.glob("*.py")), ids=lambda p: p.name)
def test_kernels_import_only_numerics(path):
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            roots = {alias.name.split(".")[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            if node.level > 0:  # a relative import stays inside kernels/
                continue
            roots = {node.module.split(".")[0]}
        else:
            continue
        assert roots <= ALLOWED, f"{path.name}:{node.lineno} imports {roots - ALLOWED}"
