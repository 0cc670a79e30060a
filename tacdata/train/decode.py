"""A fast frame decoder for dataset video features: one pass per sample, only what is needed.

LeRobot's pyav path opens the file, seeks to the keyframe before the first timestamp asked
for and converts every frame up to the last one to RGB (49 frames for 13 at stride 4).
:class:`FrameDecoder` instead keeps files open per worker, asks each file's
:class:`~tacdata.video.index.VideoIndex` (read once, cached per process) for the frames
nearest the times and their keyframes, and decodes only the packets from each wanted frame's
keyframe up to it; only requested frames are converted to RGB.
The conversion (``to_ndarray(format="rgb24")``) and the frame choice (nearest presentation
time within ``tolerance_s``) are LeRobot's, so both return identical pixels.
"""

from __future__ import annotations

import gc
import os
import warnings
from collections import OrderedDict
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import av
import numpy as np

from tacdata.errors import DecodeError
from tacdata.malloc import keep_freed_memory
from tacdata.video.errors import FFMPEG_ERRORS, decode_error
from tacdata.video.ffmpeg_log import no_python_log_callback
from tacdata.video.index import IndexCache, VideoIndex

__all__ = ["FrameDecoder", "LeRobotFrameDecoder"]

#: Containers a forked process inherited from its parent, referenced so they are never freed
#: there: freeing one frees the parent's codec context, whose decoder threads (dav1d's) do not
#: exist in the child, and the child hangs (``pthread_cond_destroy``) or crashes
#: (``pthread_join``). Their pages stay shared with the parent, untouched.
_INHERITED: list[Any] = []
# The same holds for containers the parent had already dropped but not yet collected (their
# reference cycles wait for the garbage collector): a forked child (a DataLoader worker)
# freezes everything it inherits, so its collector never frees the parent's objects. This is
# gc.freeze's documented use for fork without exec; it also spares the shared pages from
# copy-on-write.
os.register_at_fork(after_in_child=gc.freeze)


class _OpenVideo:
    """An open container of one video file."""

    def __init__(self, path: Path, index: VideoIndex, threads: int | None) -> None:
        self.path = path
        self.index = index
        try:
            self.container: Any = av.open(str(path))
        except FFMPEG_ERRORS as exc:
            raise decode_error(exc, "cannot open video", file=path) from exc
        self.stream = self.container.streams.video[0]
        no_python_log_callback()  # FFmpeg's threads must not log through Python (it deadlocks)
        if threads is not None:
            self.stream.thread_type = "SLICE" if threads == 1 else "AUTO"
            self.stream.thread_count = threads

    def close(self) -> None:
        self.container.close()


class FrameDecoder:
    """Decode frames of video files at given times, with files kept open per process.

    Per call it seeks once, to the keyframe before the first frame wanted, and demuxes
    forward. Packets of a stream without frame reordering are decoded only from the keyframe
    before each wanted frame up to that frame; the others are skipped undecoded (nothing
    after a keyframe references them). Streams with reordering (B-frames) decode every
    packet from the first keyframe on.

    Safe to hand to ``DataLoader`` workers: open files are per process and are not pickled.

    Args:
        tolerance_s: Maximum distance between a requested time and the frame returned.
        max_open: Open files kept per process (least recently used closed first).
        threads: Codec threads per open file; ``None`` uses one inside ``DataLoader``
            workers (they already fill the cores) and the codec's default elsewhere.
    """

    def __init__(self, *, tolerance_s: float = 1e-4, max_open: int = 8, threads: int | None = None) -> None:
        self.tolerance_s = tolerance_s
        self.max_open = max_open
        self.threads = threads
        self._pid = os.getpid()
        self._open: OrderedDict[Path, _OpenVideo] = OrderedDict()
        self._indexes = IndexCache(max(32, max_open))
        self.decoded = 0  # packets decoded so far (for benchmarks)
        keep_freed_memory()  # forked DataLoader workers inherit it

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_open"] = OrderedDict()
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        keep_freed_memory()  # a spawned worker: its own process, tuned the same
        self.__dict__.update(state)

    def _check_process(self) -> None:
        if os.getpid() != self._pid:  # forked: the parent's containers are not ours to use or free
            _INHERITED.extend(self._open.values())
            self._open = OrderedDict()
            self._pid = os.getpid()

    def _threads(self) -> int | None:
        if self.threads is not None:
            return self.threads
        import torch.utils.data

        return 1 if torch.utils.data.get_worker_info() is not None else None

    def index(self, path: Path) -> VideoIndex:
        """The (cached) whole-file index of ``path``.

        Raises:
            DecodeError: The file cannot be demuxed or holds no keyframe.
        """
        idx = self._indexes.get(path)
        if not len(idx.keyframe_pts):
            raise DecodeError("video has no keyframe; re-encode it", file=path)
        return idx

    def _video(self, path: Path) -> _OpenVideo:
        self._check_process()
        video = self._open.get(path)
        if video is None:
            video = _OpenVideo(path, self.index(path), self._threads())
            self._open[path] = video
            while len(self._open) > self.max_open:
                self._open.popitem(last=False)[1].close()
        else:
            self._open.move_to_end(path)
        return video

    def decode(self, path: Path, times_s: Sequence[float]) -> np.ndarray:
        """Frames of ``path`` nearest each time (seconds), as ``(N, H, W, 3)`` uint8 in request order.

        Raises:
            DatasetError: A time has no frame within ``tolerance_s``.
            DecodeError: The file cannot be opened or decoded.
        """
        path = Path(path)
        video = self._video(path)
        wanted = video.index.nearest(np.asarray(times_s, dtype=np.float64), self.tolerance_s)
        try:
            images = self._decode_pts(video, np.unique(wanted))
        except FFMPEG_ERRORS as exc:
            self._drop(path)
            raise decode_error(
                exc, "video decode failed", hint="the file is corrupt or truncated", file=path
            ) from exc
        first = next(iter(images.values()))
        out = np.empty((len(wanted), *first.shape), dtype=first.dtype)
        for i, pts in enumerate(wanted.tolist()):
            out[i] = images[pts]
        return out

    def _decode_pts(self, video: _OpenVideo, targets: np.ndarray) -> dict[int, np.ndarray]:
        index = video.index
        todo = set(targets.tolist())
        needed = None if index.reorders else index.decode_set(targets)
        video.container.seek(
            index.keyframe_before(int(targets[0])), backward=True, any_frame=False, stream=video.stream
        )
        codec = video.stream.codec_context
        images: dict[int, np.ndarray] = {}
        last = int(targets[-1])
        for packet in video.container.demux(video.stream):
            if packet.pts is not None and needed is not None and packet.pts not in needed:
                if packet.pts > last:
                    break
                continue
            self.decoded += 1
            for frame in codec.decode(packet):
                if frame.pts in todo:
                    images[frame.pts] = frame.to_ndarray(format="rgb24")
                    todo.discard(frame.pts)
            if not todo:
                return images
        for frame in codec.decode(None):  # drain a decoder that holds frames back
            if frame.pts in todo:
                images[frame.pts] = frame.to_ndarray(format="rgb24")
                todo.discard(frame.pts)
        if todo:
            self._drop(video.path)
            pts = min(todo)
            raise DecodeError(
                f"frame at pts {pts} not produced by the decoder; the file is truncated or corrupt",
                file=video.path,
                time_s=float(pts * index.time_base),
            )
        return images

    def _drop(self, path: Path) -> None:
        video = self._open.pop(path, None)
        if video is not None:
            video.close()

    def close(self) -> None:
        """Close every open file of this process."""
        self._check_process()
        for video in self._open.values():
            video.close()
        self._open.clear()


class LeRobotFrameDecoder:
    """LeRobot's own pyav decoder behind :class:`FrameDecoder`'s interface (the reference path)."""

    def __init__(self, *, tolerance_s: float = 1e-4) -> None:
        self.tolerance_s = tolerance_s

    def decode(self, path: Path, times_s: Sequence[float]) -> np.ndarray:
        """Frames nearest each time as ``(N, H, W, 3)`` uint8, decoded by LeRobot (pyav backend)."""
        import torch

        from tacdata.dataset.lerobot import decode_video_frames

        try:
            with warnings.catch_warnings():  # torchvision's video API deprecation notice, every call
                warnings.simplefilter("ignore", UserWarning)
                frames = decode_video_frames(Path(path), list(times_s), self.tolerance_s, "pyav")
        except Exception as exc:  # FrameTimestampError, av errors
            raise DecodeError(f"LeRobot could not decode the frames ({exc})", file=path) from exc
        # LeRobot returns float32 u8/255: multiplying back and rounding is exact.
        images: np.ndarray = (frames * 255).round().to(torch.uint8).permute(0, 2, 3, 1).numpy()
        return images

    def close(self) -> None:
        """Nothing to close: LeRobot opens the file on every call."""
