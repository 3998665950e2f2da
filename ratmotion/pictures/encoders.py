"""Writing an animation's frames to a file: GIF with pillow (one adaptive palette for all
frames, so that unchanged pixels stay unchanged and pillow stores only the changed rectangle of
each frame), MP4 (H.264) with the ffmpeg of imageio-ffmpeg; the check of the target and of the
size options, the size limit (a file larger than ``max_bytes`` is rendered again at a lower
resolution, then with fewer frames: :func:`_write_frames`) and :class:`Animation`, what was
written.
"""

from __future__ import annotations

import io
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ratmotion.errors import InvalidInputError

__all__ = ["ANIMATION_SUFFIXES", "MAX_BYTES", "Animation", "mp4_available"]

#: Animation formats by suffix.
ANIMATION_SUFFIXES = (".gif", ".mp4")
#: Default size limit of the written file (bytes).
MAX_BYTES = 2 * 2**20
#: Longest hold of the last frame (ms), so that a looping GIF shows where the motion ends.
END_HOLD_MS = 800
#: Fewest frames and lowest resolution the size limit may go down to.
MIN_FRAMES, MIN_DPI = 8, 30


@dataclass(frozen=True)
class Animation:
    """What :func:`~ratmotion.pictures.animation.write_animation` (or
    :func:`~ratmotion.pictures.fourbar_animation.write_fourbar_animation`) wrote.

    Attributes
    ----------
    path : Path
    frames : int
        Frames written.
    frame_ms : int
        Display time of each frame (ms; the last frame is held up to :data:`END_HOLD_MS` more).
    width, height : int
        Frame size in pixels.
    bytes : int
        File size.
    dpi : float
        Resolution the frames were drawn at.
    timing : str
        ``"retimed"`` or ``"parameter"`` (:class:`~ratmotion.pictures.frames.FrameSchedule`).
    parameters : (n,) float
        The motion's parameter at each frame (read-only).
    to_pixels : (2, 3) float
        The affine map from drawing-plane coordinates (planar: world x, y; spatial:
        ``view`` coordinates ``(e1 . p, e2 . p)``) to pixel coordinates (column, row from the
        top) of the frames.
    view : (3, 3) float or None
        Spatial: the view basis rows ``(e1, e2, d)``
        (:func:`~ratmotion.pictures.frame_drawing.view_basis`); None when planar.
    """

    path: Path
    frames: int
    frame_ms: int
    width: int
    height: int
    bytes: int
    dpi: float
    timing: str
    parameters: NDArray
    to_pixels: NDArray
    view: NDArray | None

    def __post_init__(self) -> None:
        for name in ("parameters", "to_pixels", "view"):
            v = getattr(self, name)
            if v is not None:
                v = np.array(v, dtype=float)
                v.setflags(write=False)
                object.__setattr__(self, name, v)


def _ffmpeg_exe() -> str | None:
    """The ffmpeg executable for MP4: imageio-ffmpeg's (the system's ffmpeg where
    ``IMAGEIO_FFMPEG_EXE`` names one, else the binary its wheel ships), or None."""
    try:
        import imageio_ffmpeg

        return str(imageio_ffmpeg.get_ffmpeg_exe())
    except (ImportError, RuntimeError, OSError):
        return None


def mp4_available() -> bool:
    """Whether an MP4 encoder is there: the ffmpeg of imageio-ffmpeg (a dependency)."""
    return _ffmpeg_exe() is not None


def _check_target(path: Any) -> tuple[Path, str]:
    if not isinstance(path, (str, Path)) or not str(path):
        raise InvalidInputError(f"path: expected a file name ending in .gif or .mp4, got {path!r}")
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in ANIMATION_SUFFIXES:
        raise InvalidInputError(f"{path}: unknown animation format {path.suffix!r} "
                                "(expected .gif or .mp4)")
    if suffix == ".mp4" and not mp4_available():
        raise InvalidInputError(f"{path}: cannot write '.mp4': no MP4 encoder (imageio-ffmpeg "
                                "finds no ffmpeg); install imageio-ffmpeg or write a .gif")
    return path, suffix


def _check_options(max_bytes: Any, dpi: Any, width: Any) -> None:
    if isinstance(max_bytes, bool) or not isinstance(max_bytes, (int, np.integer)) or max_bytes <= 0:
        raise InvalidInputError(f"max_bytes: must be an integer > 0, got {max_bytes!r}")
    for name, value in (("dpi", dpi), ("width", width)):
        if isinstance(value, bool) or not isinstance(value, (int, float, np.number)) or not (
                math.isfinite(value) and value > 0):
            raise InvalidInputError(f"{name}: must be a finite number > 0, got {value!r}")


def _encode_gif(frames: list[NDArray], frame_ms: int, key: tuple = ()) -> bytes:
    """A looping GIF of RGB frames with one adaptive palette (pillow, median cut over the
    first, middle and last frames and a swatch of each ``key`` colour (RGB in [0, 1]), so that
    small marks keep their colour)."""
    from PIL import Image

    n = len(frames)
    parts = [frames[0], frames[n // 2], frames[-1]]
    if key:
        w = frames[0].shape[1]
        rows = max(2, frames[0].shape[0] // 20)
        swatch = np.repeat(np.round(255 * np.asarray(key, dtype=float)).astype(np.uint8), rows, axis=0)
        parts.append(np.broadcast_to(swatch[:, None, :], (len(swatch), w, 3)))
    probe = np.ascontiguousarray(np.concatenate(parts, axis=0))
    palette = Image.fromarray(probe).quantize(colors=128, method=Image.Quantize.MEDIANCUT)
    images = [Image.fromarray(f).quantize(palette=palette, dither=Image.Dither.NONE) for f in frames]
    durations = [frame_ms] * n
    durations[-1] = frame_ms + END_HOLD_MS
    buf = io.BytesIO()
    images[0].save(buf, format="GIF", save_all=True, append_images=images[1:], duration=durations,
                   loop=0, optimize=False, disposal=1)
    return buf.getvalue()


def _encode_mp4(frames: list[NDArray], frame_ms: int, path: Path) -> None:
    """An H.264 MP4 (yuv420p) of RGB frames, piped to imageio-ffmpeg's ffmpeg (sides padded
    to even numbers with white, as yuv420p needs)."""
    import imageio_ffmpeg

    h, w = frames[0].shape[:2]
    H, W = h + h % 2, w + w % 2
    pad = np.full((H, W, 3), 255, dtype=np.uint8)
    gen = imageio_ffmpeg.write_frames(str(path), (W, H), fps=1000.0 / frame_ms, codec="libx264",
                                      pix_fmt_in="rgb24", pix_fmt_out="yuv420p",
                                      macro_block_size=1, ffmpeg_log_level="error")
    gen.send(None)
    try:
        for f in frames:
            pad[:h, :w] = f[..., :3]
            gen.send(np.ascontiguousarray(pad))
    finally:
        gen.close()


def _write_frames(target: Path, suffix: str, make: Any, frames: int, dpi: float,
                  max_bytes: int, view: NDArray | None = None) -> Animation:
    """Draw the frames of ``make(dpi, frames) -> (renderer, schedule)``, encode them, and while
    the file is larger than ``max_bytes`` draw them again at a lower resolution (pixels go with
    dpi squared), then with fewer frames; write the file."""
    n, res = int(frames), float(dpi)
    while True:
        r, sched = make(res, n)
        try:
            images = [r.frame(i) for i in range(len(sched))]
        finally:
            r.close()
        if suffix == ".gif":
            data = _encode_gif(images, sched.frame_ms, getattr(r, "key_colors", ()))
            size = len(data)
        else:
            try:
                target.parent.mkdir(parents=True, exist_ok=True)
                _encode_mp4(images, sched.frame_ms, target)
            except OSError as error:
                raise InvalidInputError(f"{target}: cannot write ({error.strerror or error})") from None
            size = target.stat().st_size
        if size <= max_bytes:
            break
        ratio = max_bytes / size
        if res > MIN_DPI:
            res = max(MIN_DPI, res * math.sqrt(ratio) * 0.92)
        elif n > MIN_FRAMES:
            n = max(MIN_FRAMES, int(n * ratio * 0.9))
        else:
            if suffix != ".gif":
                target.unlink(missing_ok=True)
            raise InvalidInputError(f"{target}: the animation takes {size} bytes at {res:g} dpi "
                                    f"and {n} frames, above max_bytes = {max_bytes}")
    if suffix == ".gif":
        try:
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(data)
        except OSError as error:
            raise InvalidInputError(f"{target}: cannot write ({error.strerror or error})") from None
    h, w = images[0].shape[:2]
    return Animation(target, len(images), sched.frame_ms, w, h, size, res, sched.timing,
                     sched.parameters, r.to_pixels, view)
