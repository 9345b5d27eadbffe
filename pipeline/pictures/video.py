"""MP4 video (H.264, yuv420p, faststart) through PyAV, whose wheels carry FFmpeg and libx264.

Frames go in pixel for pixel: an odd width or height is padded by one black column or row
(yuv420p needs even sizes), never resampled. Why PyAV and not imageio-ffmpeg: an in-process API
that takes numpy frames directly and sets the codec's options (no pipe to a 170 MB static ffmpeg
binary); both bring FFmpeg with x264, so the encoder is GPL-2.0-or-later, a library dpfractal
(BSD-3-Clause) calls at run time and does not ship.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import numpy.typing as npt

__all__ = ["FPS", "even_frame", "write_mp4"]

FPS = 30
# x264's constant-quality setting: 18 is visually lossless for these flat-coloured maps.
CRF = "18"


def even_frame(rgb: npt.NDArray[np.uint8]) -> npt.NDArray[np.uint8]:
    """The frame with one black row and/or column added where its size is odd."""
    height, width = rgb.shape[:2]
    padded = np.zeros((height + height % 2, width + width % 2, 3), dtype=np.uint8)
    padded[:height, :width] = rgb[..., :3]
    return padded


def write_mp4(frames: Sequence[npt.NDArray[np.uint8]], path: str | Path, fps: int = FPS) -> Path:
    """Write RGB(A) frames (top row first, all one size) as an H.264 MP4; returns the path."""
    import av

    if len(frames) < 1:
        raise ValueError("frames: a video needs at least one frame")
    if not 1 <= fps <= 240:
        raise ValueError(f"fps: expected 1 to 240, got {fps}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    first = even_frame(frames[0])
    with av.open(str(path), mode="w", options={"movflags": "+faststart"}) as container:
        stream = container.add_stream("libx264", rate=fps)
        stream.height, stream.width = first.shape[:2]
        stream.pix_fmt = "yuv420p"
        stream.options = {"crf": CRF}
        for frame in frames:
            image = even_frame(frame)
            if image.shape != first.shape:
                raise ValueError("frames: every frame of a video must have the same size")
            for packet in stream.encode(av.VideoFrame.from_ndarray(image, format="rgb24")):
                container.mux(packet)
        for packet in stream.encode():
            container.mux(packet)
    return path
