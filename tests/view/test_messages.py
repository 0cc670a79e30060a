"""Message-based sources (MCAP): H.265 message packets logged as they are, images as JPEG."""

from __future__ import annotations

from pathlib import Path

import av
import numpy as np

from tacdata.schema import load_schema
from tacdata.sources import open_episodes
from tacdata.view import VideoMethod, view

from .conftest import REPO, blobs, read_column, scalars


def test_mcap_episode_logs_packets_and_images(mcap_episode: Path, tmp_path: Path) -> None:
    schema = load_schema(REPO / "schemas" / "flexiv_intac_mcap.yaml")
    rrd = tmp_path / "mcap.rrd"
    (log,) = view(mcap_episode, save=rrd, schema=schema)
    methods = {v.entity: v.method for v in log.videos}
    assert methods["tactile/left_wrist_left_tactile"] is VideoMethod.STREAM
    assert methods["visual/third_view"] is VideoMethod.IMAGE  # raw rgb8 messages
    reader = next(iter(open_episodes(mcap_episode)))
    topic = "/cameras/left_wrist_left_tactile"
    _, samples = read_column(rrd, "tactile/left_wrist_left_tactile", "VideoStream:sample")
    assert len(samples) == len(reader.frame_times_ns(topic))
    ctx = av.CodecContext.create("hevc", "r")
    decoded = [f for s in [*blobs(samples), None] for f in ctx.decode(av.Packet(s) if s else None)]
    assert len(decoded) == len(samples)
    width = reader.read_table("/joint_states").columns["position/gripper"] * 1000.0
    _, logged = read_column(rrd, "plots/gripper/width_mm", "Scalars:scalars")
    np.testing.assert_allclose(scalars(logged)[:, 0], width)
    assert any(n.startswith("phases: 1 holds") for n in log.notes)
