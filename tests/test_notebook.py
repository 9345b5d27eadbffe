"""scripts/explore.ipynb runs top to bottom on a real (tiny) store."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

from pipeline.compute import run_job
from pipeline.config import load_job

NOTEBOOK = Path(__file__).parents[1] / "scripts" / "explore.ipynb"


@pytest.fixture
def kernel_name(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> str:
    """A kernelspec for this very interpreter, so the notebook sees the venv's packages."""
    folder = tmp_path / "jupyter" / "kernels" / "dpfractal-test"
    folder.mkdir(parents=True)
    spec = {
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "dpfractal test",
        "language": "python",
    }
    (folder / "kernel.json").write_text(json.dumps(spec))
    monkeypatch.setenv("JUPYTER_PATH", str(tmp_path / "jupyter"))
    # Kernel runtime files (connection files) go under tmp_path too.
    monkeypatch.setenv("JUPYTER_RUNTIME_DIR", str(tmp_path / "runtime"))
    return "dpfractal-test"


def _reap(kernel: subprocess.Popen[bytes]) -> None:
    """Make sure the kernel process is dead and waited for.

    jupyter_client sends the kernel SIGKILL, waits up to 5 s for it to exit, and then gives up
    ("Wait for final termination of kernel timed out - continuing...") without waiting on the
    Popen. That Popen sits in a reference cycle (kernel manager <-> provisioner), so it is only
    garbage-collected at the end of the session, where its "subprocess N is still running"
    ResourceWarning fails the whole run under filterwarnings = error.
    """
    if kernel.poll() is None:
        kernel.kill()
    kernel.wait(timeout=60)


# On S3 it is slow (a second kernel, a moto round trip per chunk); test_object_store.py opens
# an S3 store as a notebook does in the default suite.
@pytest.mark.parametrize("where", ["local", pytest.param("s3", marks=pytest.mark.slow)])
def test_explore_notebook_executes_top_to_bottom(
    where: str, tmp_path: Path, kernel_name: str, monkeypatch: pytest.MonkeyPatch, request
) -> None:
    # Once on a local folder, once on an S3 store opened as pangeo users do (storage_options).
    store = str(tmp_path / "map.zarr")
    if where == "s3":
        s3 = request.getfixturevalue("s3")
        store = s3.url("maps/map.zarr")
        monkeypatch.setenv("DPFRACTAL_STORAGE_OPTIONS", json.dumps(s3.storage_options()))
    job = load_job(
        {
            "physics": {"model": "point"},
            "flip": {"t_max": 5.0},
            "grid": {"theta1": ["-pi", "pi"], "theta2": ["-pi", "pi"], "resolution": [40, 40]},
            "store": store,
            "cluster": {"workers": 0},
            "zooms": {"upper-bud": {"theta1": [1.1, 2.2], "theta2": [0.8, 1.7]}},
        }
    )
    run_job(job)
    monkeypatch.setenv("DPFRACTAL_STORE", str(job.store))
    monkeypatch.delenv("MPLBACKEND", raising=False)  # the kernel's inline backend shows figures
    notebook = nbformat.read(NOTEBOOK, as_version=4)
    client = NotebookClient(
        notebook,
        kernel_name=kernel_name,
        timeout=120,
        resources={"metadata": {"path": str(tmp_path)}},
        shutdown_kernel="immediate",  # the outputs are in by then; no 5 s graceful shutdown
    )
    client.km = client.create_kernel_manager()  # the client still owns it: execute() shuts
    client.start_new_kernel()  # this kernel down when it is done with it
    assert client.km.provisioner is not None
    kernel = client.km.provisioner.process  # the kernel's subprocess.Popen
    try:
        client.execute()
    finally:
        _reap(kernel)
    outputs = [o for cell in notebook.cells if cell.cell_type == "code" for o in cell.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    images = [o for o in outputs if "image/png" in o.get("data", {})]
    assert len(images) >= 3  # the datashader render, the dpfractal render, the histogram
    text = "".join(o.get("text", "") for o in outputs)
    assert "upper-bud: theta1 in [1.1, 2.2]" in text
