"""The zoom-video command: a continuous zoom from the whole map into a named window, each frame
its own window at the video's resolution, computed through the pipeline and encoded as MP4.

Every frame that the stored map covers at a cell per pixel is drawn from it; every other frame
is a job of its own (a store beside the map's), so an interrupted video resumes where it stopped.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Annotated

import typer

from pipeline.cli.options import CommandError, FpsOpt, OutOpt, SchemeOpt, StoreArg, ZoomNameArg
from pipeline.cli.progress import JobProgress, terminal
from pipeline.cli.reports import say_cluster_started
from pipeline.cli.stores import colour_scale, default_out, open_store_map, reads_store, stem
from pipeline.cli.zoom import cluster_for
from pipeline.locations import sibling

if TYPE_CHECKING:  # imported where used, so that --help loads none of them
    from pipeline.config import Job

__all__ = ["COMMANDS", "zoom_video"]

LARGEST = 4096  # px: the longest side x264 takes here at any level


class _Share:
    """One job's progress, forwarded to the bar over the whole video."""

    def __init__(self, bar: JobProgress) -> None:
        self._bar = bar

    def start(self, tasks: int, points: int) -> None:
        del tasks, points  # the bar was started once, with every frame's work

    def advance(self, points: int) -> None:
        self._bar.advance(points)


def _frame_job(job: Job, window: object, width: int, height: int, path: str) -> Job:
    from pipeline.config import load_job

    config = job.model_dump(mode="json")
    config["grid"] = {
        "theta1": [max(-math.pi, window.theta1[0]), min(math.pi, window.theta1[1])],
        "theta2": [max(-math.pi, window.theta2[0]), min(math.pi, window.theta2[1])],
        "resolution": [width, height],
        "tile": [min(width, 256), min(height, 256)],
    }
    return load_job(config | {"store": path, "zooms": {}})


@reads_store
def zoom_video(
    store: StoreArg,
    name: ZoomNameArg,
    frames: Annotated[int, typer.Option(help="Frames of the video (at least 2).")] = 60,
    depth: Annotated[
        float, typer.Option(help="Zoom factor from the first frame to the last.")
    ] = 100.0,
    size: Annotated[int, typer.Option(help="Longer side of the video (px).")] = 480,
    fps: FpsOpt = 30,
    workers: Annotated[
        int | None,
        typer.Option(min=0, help="Local worker processes; 0 computes here (default: the job's)."),
    ] = None,
    scheme: SchemeOpt = "log",
    out: OutOpt = None,
) -> None:
    """Zoom from the whole map into a named window, frame by frame, and write it as an MP4."""
    from pipeline.compute import cluster_client, plan_job, run_job
    from pipeline.pictures import (
        Frame,
        captioned,
        cells_in,
        fit_size,
        render_frame,
        write_mp4,
        zoom_windows,
    )
    from pipeline.store import saved_job

    if frames < 2:
        raise CommandError(f"--frames: expected at least 2, got {frames}")
    if not (math.isfinite(depth) and depth >= 1):
        raise CommandError(f"--depth: expected a finite factor >= 1, got {depth}")
    if not 2 <= size <= LARGEST:
        raise CommandError(f"--size: expected 2 to {LARGEST} px, got {size}")
    if not 1 <= fps <= 240:
        raise CommandError(f"--fps: expected 1 to 240, got {fps}")
    levels, info = open_store_map(store)
    if name not in info.zooms:
        known = ", ".join(sorted(info.zooms)) or "none"
        raise CommandError(f"the store's job has no zoom {name!r} (it has: {known})")
    scale = colour_scale(info, scheme, "bmy", None)
    target = info.zooms[name]
    centre = (sum(target.theta1) / 2, sum(target.theta2) / 2)
    width, height = fit_size(info.shape, size)
    windows = zoom_windows(info.extent, centre, depth, frames)
    job = saved_job(store)
    base = stem(store)
    computed: dict[int, Job] = {}
    for k, window in enumerate(windows):
        cols = cells_in(levels[0]["theta1"].values, *window.theta1)
        rows = cells_in(levels[0]["theta2"].values, *window.theta2)
        if cols < width or rows < height:  # the stored map is too coarse here
            # The folder names the video's settings: another --size or --depth is another video.
            folder = f"{base}-{name}-video-{width}x{height}-depth{depth:g}-{frames}frames"
            path = sibling(job.store, f"{folder}/frame-{k:04d}.zarr")
            computed[k] = _frame_job(job, window, width, height, str(path))
    pending = [plan_job(frame_job)[2] for frame_job in computed.values()]
    terminal().print(
        f"zoom into {name!r} by {depth:g} in {frames} frames of {width} x {height}: "
        f"{frames - len(computed)} from the stored map, {len(computed)} computed "
        f"({sum(not tasks for tasks in pending)} of them already in their stores)"
    )
    cluster = cluster_for(job, workers, list(computed.values()))
    with cluster_client(cluster, started=say_cluster_started) as client:
        with JobProgress(f"{base}-{name} video") as bar:
            bar.start(sum(map(len, pending)), sum(t.points for tasks in pending for t in tasks))
            for frame_job in computed.values():
                run_job(frame_job, client, _Share(bar))
    images = []
    for k, window in enumerate(windows):
        source, source_info = (
            (levels, info) if k not in computed else open_store_map(computed[k].store)
        )
        picture = render_frame(source, Frame(window, width, height), source_info, scale)
        zoom = depth ** (k / (frames - 1))
        mid1, mid2 = sum(window.theta1) / 2, sum(window.theta2) / 2
        caption = f"x{zoom:.3g}   theta1 {mid1:.6f}, theta2 {mid2:.6f}"
        images.append(captioned(picture.rgba, caption))
    path = write_mp4(images, default_out(store, out) / f"{base}-{name}-zoom.mp4", fps)
    terminal().print(f"wrote {path} ({frames} frames at {fps} fps)")


# (command, an example for its --help), registered by cli/app.py.
COMMANDS = [
    (zoom_video, "dpfractal zoom-video out/seed-10M.zarr upper-bud --frames 60 --depth 100")
]
