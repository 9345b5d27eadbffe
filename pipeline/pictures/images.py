"""Image writers: PNG for maps and tiles, GIF for animations, and caption strips."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import numpy.typing as npt
from PIL import Image, ImageDraw

__all__ = ["captioned", "write_gif", "write_png"]


def write_png(rgba: npt.NDArray[np.uint8], path: str | Path) -> Path:
    """Write an RGBA image (opaque) as an RGB PNG; returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    # compress_level 1: a 3162² map writes in a fraction of the time of the default 6, for a
    # file about 30 % larger.
    Image.fromarray(np.ascontiguousarray(rgba[..., :3])).save(path, compress_level=1)
    return path


def captioned(frame: npt.NDArray[np.uint8], caption: str) -> npt.NDArray[np.uint8]:
    """The RGB frame with an 18-pixel white strip below it holding the caption."""
    image = Image.fromarray(np.ascontiguousarray(frame[..., :3]))
    strip = Image.new("RGB", (image.width, image.height + 18), (255, 255, 255))
    strip.paste(image, (0, 0))
    ImageDraw.Draw(strip).text((4, image.height + 3), caption, fill=(0, 0, 0))
    return np.asarray(strip)


def write_gif(
    frames: Sequence[npt.NDArray[np.uint8]],
    path: str | Path,
    captions: Sequence[str] | None = None,
    duration_ms: int = 200,
) -> Path:
    """Write RGBA frames (top row first) as a looping GIF, each with an optional caption strip."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    images = []
    for k, frame in enumerate(frames):
        rgb = captioned(frame, captions[k]) if captions is not None else frame[..., :3]
        image = Image.fromarray(np.ascontiguousarray(rgb))
        # An adaptive palette per frame: 256 colours hold the colormap and the fixed colours.
        images.append(image.quantize(colors=256, method=Image.Quantize.MEDIANCUT, dither=0))
    images[0].save(path, save_all=True, append_images=images[1:], duration=duration_ms, loop=0)
    return path
