"""The `dpfractal` command line: app (registration, the exit-status table), jobs, pictures,
zoom, experiments, shared options and progress. Nothing else in the project imports it.
"""

from pipeline.cli.app import app, main

__all__ = ["app", "main"]
