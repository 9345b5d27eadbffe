"""dpfractal's pipeline, in wings: the core (errors, angles, config, tiling), metrics (what a
cell stores), store (one job's zarr store behind a backend), compute (tasks, scheduler,
cluster), pictures (the read side), experiments (no store) and cli (the `dpfractal` command).
Imports run one way, in that order; tests/test_layering.py holds the table.
"""
