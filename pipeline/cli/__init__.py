"""The `dpfractal` command line: app (registration, the exit-status table, signals), jobs,
verify, pictures, zoom, experiments, shared options, progress and reports. Nothing else in the
project imports it.
"""

from pipeline.cli.app import app, entry, main

__all__ = ["app", "entry", "main"]
