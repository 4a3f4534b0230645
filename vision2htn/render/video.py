"""Writing rendered frames to an ``.mp4`` file, atomically, and the easing used for motion.

:class:`VideoSink` opens an opencv ``VideoWriter`` with the ``mp4v`` codec on a temporary file
next to the target and moves it into place only when every frame was written, so a crash never
leaves a half-written ``demo.mp4``.  A writer that does not open (opencv built without a video
backend, a folder that cannot be written) raises :class:`~vision2htn.render.state.RenderError`.

>>> import numpy as np, tempfile, pathlib
>>> out = pathlib.Path(tempfile.mkdtemp()) / "clip.mp4"
>>> with VideoSink(out, (32, 24), fps=5) as sink:
...     for _ in range(3):
...         sink.write(np.zeros((24, 32, 3), np.uint8))
>>> out.exists(), sink.frames
(True, 3)
"""

from __future__ import annotations

import math
import os
import queue
import tempfile
import threading
from pathlib import Path
from types import TracebackType

import cv2
import numpy as np
import numpy.typing as npt

from .state import RenderError

__all__ = ["FOURCC", "GOP_SIZE", "VideoSink", "ease", "frames_for"]

#: the codec of every rendered video (MPEG-4 part 2: in every opencv build with ffmpeg)
FOURCC = "mp4v"
#: frames between key frames: rendered scenes are mostly still, so a long group of pictures
#: makes files about 2.5 times smaller than opencv's default of 12
GOP_SIZE = 250

Image = npt.NDArray[np.uint8]


def ease(t: float) -> float:
    """Smooth ease-in-out (cosine) of ``t`` in [0, 1]: starts and stops gently.

    >>> ease(0.0), ease(0.5), ease(1.0)
    (0.0, 0.5, 1.0)
    """
    t = min(1.0, max(0.0, t))
    return round(0.5 - 0.5 * math.cos(math.pi * t), 9)


def frames_for(seconds: float, fps: float, minimum: int = 2) -> int:
    """Frames a motion of ``seconds`` takes at ``fps`` (at least ``minimum``).

    >>> frames_for(0.5, 10), frames_for(0.01, 10)
    (5, 2)
    """
    return max(minimum, round(seconds * fps))


class VideoSink:
    """An ``mp4v`` video being written: ``write`` frames, then close (or use ``with``)."""

    def __init__(self, path: str | Path, size: tuple[int, int], fps: float) -> None:
        self.path = Path(path)
        self.size = (int(size[0]), int(size[1]))
        self.fps = float(fps)
        self.frames = 0
        if self.size[0] < 2 or self.size[1] < 2:
            raise RenderError(f"video size must be at least 2x2, got {size[0]}x{size[1]}")
        if not (math.isfinite(self.fps) and self.fps > 0):
            raise RenderError(f"fps must be a positive number, got {fps}")
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise RenderError(f"cannot create the folder of {self.path}: {exc.strerror}") from exc
        suffix = self.path.suffix or ".mp4"
        # the temporary file keeps the suffix: opencv picks the container from it
        fd, tmp = tempfile.mkstemp(prefix=f".{self.path.stem}.", suffix=f".tmp{suffix}",
                                   dir=self.path.parent)
        os.close(fd)
        self._tmp = Path(tmp)
        fourcc = cv2.VideoWriter.fourcc(*FOURCC)
        gop = getattr(cv2, "VIDEOWRITER_PROP_GOP_SIZE", None)
        self._writer = cv2.VideoWriter()
        if gop is not None:
            self._writer.open(
                str(self._tmp), cv2.CAP_FFMPEG, fourcc, self.fps, self.size, [int(gop), GOP_SIZE]
            )
        if not self._writer.isOpened():
            # an opencv without the property (or without the ffmpeg backend): its defaults
            self._writer.open(str(self._tmp), fourcc, self.fps, self.size)
        if not self._writer.isOpened():
            self._writer.release()
            self._tmp.unlink(missing_ok=True)
            raise RenderError(
                f"cannot open a video writer for {self.path} (codec {FOURCC!r}, "
                f"{self.size[0]}x{self.size[1]} at {self.fps:g} fps): is opencv built with "
                "ffmpeg, and is the suffix a video container such as .mp4?"
            )
        self._closed = False
        self._error: Exception | None = None
        self._queue: queue.Queue[tuple[Image, int] | None] = queue.Queue(maxsize=32)
        self._thread = threading.Thread(target=self._encode, name="video-encoder", daemon=True)
        self._thread.start()

    def write(self, image: Image, repeat: int = 1) -> None:
        """Append ``image`` (H×W×3 BGR ``uint8`` of the sink's size) ``repeat`` times."""
        h, w = image.shape[:2]
        if (w, h) != self.size or image.ndim != 3 or image.dtype != np.uint8:
            raise RenderError(
                f"frame of shape {image.shape} ({image.dtype}) does not fit a "
                f"{self.size[0]}x{self.size[1]} BGR video"
            )
        if self._error is not None:
            raise RenderError(f"writing {self.path} failed: {self._error}")
        # the encoder runs in a thread (opencv releases the GIL), so drawing the next frames
        # overlaps encoding these; the queue is bounded, so memory stays small
        self._queue.put((image, repeat))
        self.frames += repeat

    def _encode(self) -> None:
        while True:
            item = self._queue.get()
            if item is None:
                return
            image, repeat = item
            if self._error is not None:
                continue  # drain after a failure
            try:
                for _ in range(repeat):
                    self._writer.write(image)
            except Exception as exc:  # pragma: no cover - opencv failing mid-stream
                self._error = exc

    def _finish(self) -> None:
        if self._thread.is_alive():
            self._queue.put(None)
            self._thread.join()
        self._writer.release()

    def close(self) -> Path:
        """Finish the file and move it into place."""
        if not self._closed:
            self._closed = True
            self._finish()
            if self._error is not None:
                self._tmp.unlink(missing_ok=True)
                raise RenderError(f"writing {self.path} failed: {self._error}")
            if self.frames == 0:
                self._tmp.unlink(missing_ok=True)
                raise RenderError(f"no frames were written to {self.path}")
            os.replace(self._tmp, self.path)
        return self.path

    def abort(self) -> None:
        """Drop the temporary file (after an error)."""
        if not self._closed:
            self._closed = True
            self._finish()
            self._tmp.unlink(missing_ok=True)

    def __enter__(self) -> VideoSink:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()
