"""FFmpeg's threads never log through PyAV's Python callback (it deadlocks freeing a decoder).

Seen as a hang in ``avcodec_free_context``: a generator of frames closed mid-stream while a
frame thread waited for the GIL inside PyAV's log callback, which ``import torchvision.io``
(LeRobot imports it) installs.
"""

from __future__ import annotations

import logging
from collections.abc import Iterator
from pathlib import Path

import av
import av.logging
import pytest

from tacdata.errors import DecodeError
from tacdata.sources.messages.video import PacketDecoder
from tacdata.video.decode import set_threads

#: An HEVC parameter set FFmpeg rejects with a log line (``vps_reserved_three_2bits``).
BAD_HEVC = b"\x00\x00\x01\x40\x01" + bytes(range(256)) * 4


@pytest.fixture
def python_log_callback() -> Iterator[list[logging.LogRecord]]:
    """PyAV's Python callback installed, as ``import torchvision.io`` does; the records it gets."""
    records: list[logging.LogRecord] = []

    class Keep(logging.Handler):
        def emit(self, record: logging.LogRecord) -> None:
            records.append(record)

    handler = Keep(level=logging.DEBUG)
    logger = logging.getLogger("libav")
    logger.addHandler(handler)
    skip, level = av.logging.get_skip_repeated(), av.logging.get_level()
    av.logging.set_skip_repeated(False)  # each test logs the same line
    av.logging.set_level(av.logging.ERROR)
    try:
        yield records
    finally:
        av.logging.set_level(level)  # as the process had it (LeRobot's import sets ERROR)
        av.logging.set_skip_repeated(skip)
        logger.removeHandler(handler)


def _decode_bad(ctx: av.CodecContext) -> None:
    try:
        ctx.decode(av.Packet(BAD_HEVC))
        ctx.decode(None)
    except av.error.FFmpegError:
        pass


def test_the_callback_would_catch_the_log_line(python_log_callback: list[logging.LogRecord]) -> None:
    """The probe works: without tacdata's guard the line reaches Python's logging."""
    ctx = av.CodecContext.create("hevc", "r")
    ctx.thread_type = "AUTO"
    _decode_bad(ctx)
    assert python_log_callback, "FFmpeg logged nothing through the Python callback"


def test_frame_threads_log_through_ffmpegs_own_callback(python_log_callback: list[logging.LogRecord]) -> None:
    ctx = av.CodecContext.create("hevc", "r")
    set_threads(ctx, True)
    _decode_bad(ctx)
    assert not python_log_callback


def test_packet_decoder_threads_do_not_log_through_python(
    python_log_callback: list[logging.LogRecord],
) -> None:
    decoder = PacketDecoder("hevc", threads=True)
    with pytest.raises(DecodeError):
        list(decoder.decode(BAD_HEVC))
        list(decoder.flush())
    assert not python_log_callback


_OPEN_CUT_MP4 = """
import sys
import av
from tacdata.video.ffmpeg_log import ffmpeg_quiet
ffmpeg_quiet()
try:
    av.open(sys.argv[1])
except av.error.FFmpegError as exc:
    print("refused:", exc.strerror)
"""


@pytest.mark.parametrize(("level", "shown"), [(None, False), ("error", True)])
def test_ffmpeg_lines_are_off_unless_asked_for(level: str | None, shown: bool, tmp_path: Path) -> None:
    """tacdata's one-line errors carry FFmpeg's reason; FFmpeg's own line is not printed beside."""
    import os
    import subprocess
    import sys

    import numpy as np

    from tacdata.video.ffmpeg_log import LOGLEVEL_VARIABLE
    from tests.conftest import REPO

    path = tmp_path / "cut.mp4"
    with av.open(str(path), "w") as out:
        stream = out.add_stream("libx264", rate=10)
        stream.width, stream.height, stream.pix_fmt = 32, 32, "yuv420p"
        for _ in range(5):
            frame = av.VideoFrame.from_ndarray(np.zeros((32, 32, 3), np.uint8), format="rgb24")
            out.mux(stream.encode(frame))
        out.mux(stream.encode(None))
    data = path.read_bytes()
    path.write_bytes(data[: data.find(b"moov") - 4])  # the index (moov, written last) is gone
    env = {k: v for k, v in os.environ.items() if k != LOGLEVEL_VARIABLE}
    if level is not None:
        env[LOGLEVEL_VARIABLE] = level
    run = subprocess.run(
        [sys.executable, "-c", _OPEN_CUT_MP4, str(path)], cwd=REPO, env=env, capture_output=True, text=True
    )
    assert "refused: Invalid data found" in run.stdout, run.stdout + run.stderr
    assert ("moov atom not found" in run.stderr) is shown, run.stderr
