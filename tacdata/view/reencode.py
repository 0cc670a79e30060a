"""AV1 re-encodes of HEVC videos, for viewers that cannot decode HEVC (most web browsers).

rerun 0.26's ``VideoStream`` has no AV1, so the re-encode is an in-memory MP4 logged as
``rr.AssetVideo`` with one ``rr.VideoFrameReference`` per frame. Frames are decoded and
encoded one at a time; only the (compressed) AV1 bytes are held.
"""

from __future__ import annotations

import io
import os
from collections.abc import Iterable
from fractions import Fraction

import av
import numpy as np
import rerun as rr

from tacdata.errors import DecodeError
from tacdata.view.timeline import SampleTimes

__all__ = ["AV1_CRF", "encode_av1", "log_av1"]

#: Constant rate factor of the re-encode (SVT-AV1 scale 1-63): visually close at small sizes.
AV1_CRF = 30
#: Encoders tried in order: SVT-AV1 is several times faster than libaom at equal quality.
_ENCODERS = ("libsvtav1", "libaom-av1")


def encode_av1(frames: Iterable[np.ndarray], fps: float) -> tuple[bytes, int]:
    """``(MP4 bytes, frames)``: RGB ``(H, W, 3)`` frames as AV1, one keyframe a second, no reordering."""
    os.environ.setdefault("SVT_LOG", "1")  # SVT-AV1 prints its banner to stderr unless told not to
    buf = io.BytesIO()
    n = 0
    with av.open(buf, "w", format="mp4") as out:
        stream: av.VideoStream | None = None
        for image in frames:
            if stream is None:
                stream = _add_stream(out, fps, width=image.shape[1], height=image.shape[0])
            frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(image[..., :3]), format="rgb24")
            out.mux(stream.encode(frame))
            n += 1
        if stream is not None:
            out.mux(stream.encode(None))
    return (buf.getvalue() if n else b""), n


def _add_stream(out: av.container.OutputContainer, fps: float, *, width: int, height: int) -> av.VideoStream:
    rate = Fraction(fps).limit_denominator(1001)
    gop = max(1, round(fps))
    errors = []
    for name in _ENCODERS:
        options = (
            {"preset": "10", "crf": str(AV1_CRF), "svtav1-params": f"pred-struct=1:keyint={gop}"}
            if name == "libsvtav1"
            else {"cpu-used": "8", "crf": str(AV1_CRF), "usage": "realtime", "lag-in-frames": "0"}
        )
        options["g"] = str(gop)
        try:
            stream = out.add_stream(name, rate=rate, options=options)
        except (av.error.FFmpegError, ValueError) as exc:  # encoder not built into this PyAV
            errors.append(f"{name}: {exc}")
            continue
        assert isinstance(stream, av.VideoStream)
        stream.width, stream.height = width - width % 2, height - height % 2
        stream.pix_fmt = "yuv420p"
        return stream
    raise DecodeError(f"no AV1 encoder in PyAV's FFmpeg ({'; '.join(errors)}); use --hevc keep")


def log_av1(rec: rr.RecordingStream, entity: str, frames: Iterable[np.ndarray], times: SampleTimes) -> int:
    """Re-encode ``frames`` to AV1 and log them on ``entity`` at ``times``; frames logged.

    Each frame is referenced by the asset's own timestamp, so the encode's frame rate (the
    mean rate of ``times``) only sets how the file would play on its own.
    """
    contents, n = encode_av1(frames, _mean_rate(times))
    if n == 0:
        return 0
    asset = rr.AssetVideo(contents=contents, media_type="video/mp4")
    rec.log(entity, asset, static=True)
    refs = np.asarray(asset.read_frame_timestamps_nanos(), dtype=np.int64)
    n = min(n, len(refs), len(times))
    rec.send_columns(
        entity, indexes=times.head(n).columns(), columns=rr.VideoFrameReference.columns_nanos(refs[:n])
    )
    return n


def _mean_rate(times: SampleTimes) -> float:
    if len(times) < 2:
        return 30.0
    span_s = float(times.time_ns[-1] - times.time_ns[0]) / 1e9
    return (len(times) - 1) / span_s if span_s > 0 else 30.0
