"""The read side of a sweep: its maps one by one, a colour scale they share, a contact sheet.

A sweep's store holds its maps along one or two leading dimensions (`mass2`, `length2`, ...);
each slice is one map, read as the standalone job it equals (`pipeline.sweep_maps.map_jobs`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt
import xarray as xr
from PIL import Image, ImageDraw

from pipeline.config import Job
from pipeline.pictures.colours import ColourScale, Scheme, shade_times
from pipeline.pictures.maps import at_horizon
from pipeline.store import StoreError, job_store
from pipeline.sweep_maps import map_jobs, map_label
from pipeline.sweep_settings import sweep_dims

__all__ = [
    "SweepMap",
    "contact_sheet",
    "read_maps",
    "shade_map",
    "shared_scale",
    "write_sweep_renders",
    "write_sweep_video",
]

# Contact-sheet cells: a thumbnail's longer side (px), and the caption strip under it.
THUMBNAIL = 192
CAPTION = 16


@dataclass(frozen=True)
class SweepMap:
    """One map of a sweep: its index along the leading dimensions, label, job and cells."""

    index: tuple[int, ...]
    label: str
    job: Job
    cells: xr.Dataset  # dimensions (theta2, theta1), lazy


def read_maps(job: Job) -> list[SweepMap]:
    """Every map of the sweep stored at `job.store`, each as of its cells' horizons."""
    if job.sweep is None:
        raise StoreError(f"{job.store}: holds one map, not a sweep")
    dataset = xr.open_zarr(job_store(job).zarr_root(read_only=True), consolidated=None)
    dims = sweep_dims(job.sweep)
    if dataset["flip_time"].dims[: len(dims)] != dims:
        raise StoreError(f"{job.store}: its arrays do not lead with the sweep's {dims}")
    maps = []
    for index, map_job in map_jobs(job):
        cells = dataset.isel(dict(zip(dims, index, strict=True)), drop=True)
        maps.append(SweepMap(index, map_label(job, index), map_job, at_horizon(cells)))
    return maps


def shared_scale(
    maps: list[SweepMap],
    scheme: Scheme = "log",
    cmap: str = "bmy",
    span: tuple[float, float] | None = None,
) -> ColourScale:
    """One colour scale for every map: from the shortest map's own lower end to t_max, so one
    colour is one flip time (s) across the family."""
    t_max = maps[0].job.flip.t_max
    units = [m.job.physics.pendulum().time_unit() for m in maps]
    if span is None:
        span = (min(min(units), t_max / 10), t_max)
    return ColourScale(scheme=scheme, span=span, time_unit=min(units), cmap=cmap)


def shade_map(cells: xr.Dataset, scale: ColourScale) -> npt.NDArray[np.uint8]:
    """RGBA of a map at one pixel per cell, theta2 increasing upwards."""
    times = np.asarray(cells["flip_time"].values, dtype=np.float32)
    return shade_times(times[::-1, :], scale)


def _thumbnail(rgba: npt.NDArray[np.uint8], label: str) -> Image.Image:
    image = Image.fromarray(np.ascontiguousarray(rgba[..., :3]))
    factor = THUMBNAIL / max(image.size)
    size = (max(1, round(image.width * factor)), max(1, round(image.height * factor)))
    image = image.resize(size, Image.Resampling.NEAREST)
    cell = Image.new("RGB", (image.width, image.height + CAPTION), (255, 255, 255))
    cell.paste(image, (0, 0))
    ImageDraw.Draw(cell).text((3, image.height + 2), label, fill=(0, 0, 0))
    return cell


def contact_sheet(
    images: list[npt.NDArray[np.uint8]], labels: list[str], shape: tuple[int, ...]
) -> npt.NDArray[np.uint8]:
    """Small multiples of the maps, row-major over the sweep's `shape` (a 1-d sweep is one
    row), each labelled with its values; a 4-px white gap between them. RGB uint8."""
    rows, cols = (1, shape[0]) if len(shape) == 1 else shape
    cells = [_thumbnail(image, label) for image, label in zip(images, labels, strict=True)]
    width, height = cells[0].size
    gap = 4
    sheet = Image.new(
        "RGB", (cols * (width + gap) + gap, rows * (height + gap) + gap), (255, 255, 255)
    )
    for k, cell in enumerate(cells):
        row, col = divmod(k, cols)
        sheet.paste(cell, (gap + col * (width + gap), gap + row * (height + gap)))
    return np.asarray(sheet)


def write_sweep_renders(job: Job, folder: Path, base: str, scale: ColourScale) -> list[Path]:
    """One PNG per map (one pixel per cell, the shared `scale`) and the contact sheet, named
    `BASE-mass2=2-log-32x24.png` and `BASE-contact-sheet-log.png` under `folder`."""
    from pipeline.pictures.images import write_png

    maps = read_maps(job)
    images, written = [], []
    for one in maps:
        rgba = shade_map(one.cells, scale)
        height, width = rgba.shape[:2]
        name = f"{base}-{one.label.replace(', ', '-')}-{scale.scheme}-{width}x{height}.png"
        written.append(write_png(rgba, folder / name))
        images.append(rgba)
    shape = tuple(len(values) for values in (job.sweep or {}).values())
    sheet = contact_sheet(images, [one.label for one in maps], shape)
    written.append(write_png(sheet, folder / f"{base}-contact-sheet-{scale.scheme}.png"))
    return written


def write_sweep_video(
    job: Job, path: Path, scale: ColourScale, fps: int, seconds_per_map: float
) -> tuple[Path, int]:
    """An MP4 across a 1-d sweep: each map at one pixel per cell on the shared `scale`, its
    values in a caption strip, held for `seconds_per_map`; (the path, frames written)."""
    from pipeline.pictures.images import captioned
    from pipeline.pictures.video import write_mp4

    if job.sweep is None or len(job.sweep) != 1:
        raise ValueError("a video runs across a sweep of one parameter")
    hold = max(1, round(fps * seconds_per_map))
    frames = [
        captioned(shade_map(one.cells, scale), one.label)
        for one in read_maps(job)
        for _ in range(hold)
    ]
    return write_mp4(frames, path, fps), len(frames)
