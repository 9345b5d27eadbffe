"""Picture commands (render, zoom, energetics, perturbation, evolution); filled in by issue 4."""

import typer


def register(app: typer.Typer) -> None:
    """Add the picture commands to the `dpfractal` app."""
