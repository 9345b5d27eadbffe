"""dpfractal's pipeline: job configs, tiling, dask scheduling, the zarr store, rendering, CLI."""
