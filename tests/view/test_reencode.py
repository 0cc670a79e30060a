"""``hevc="av1"``: HEVC videos (files and MCAP packets) re-encoded to AV1 for web viewers."""

from __future__ import annotations

import io
from pathlib import Path

import av
import numpy as np

from tacdata.schema import load_schema
from tacdata.sources import open_episodes
from tacdata.view import VideoMethod, view

from .conftest import REPO, blobs, read_column, read_static

TACTILE = "tactile/left_wrist_left_tactile"


def test_hevc_files_become_av1_assets_that_match_the_source(plug_session: Path, tmp_path: Path) -> None:
    rrd = tmp_path / "av1.rrd"
    (log,) = view(plug_session, [0], save=rrd, phases=False, hevc="av1")
    methods = {v.entity: v.method for v in log.videos}
    assert methods[TACTILE] is VideoMethod.AV1
    assert methods["visual/third_view"] is VideoMethod.STREAM  # H.264 plays everywhere
    assert not any("--hevc av1" in n for n in log.notes)
    reader = next(iter(open_episodes(plug_session)))
    source = [f.image for f in reader.iter_frames(TACTILE.split("/")[1])]
    index, refs = read_column(rrd, TACTILE, "VideoFrameReference:timestamp")
    assert len(refs) == len(source)
    assert np.all(np.diff(index) > 0)
    with av.open(io.BytesIO(blobs(read_static(rrd, TACTILE, "AssetVideo:blob"))[0])) as container:
        vs = container.streams.video[0]
        assert vs.codec_context.name in ("libdav1d", "av1", "libaom-av1")
        decoded = {
            round(float(f.pts * vs.time_base) * 1e9): f.to_ndarray(format="rgb24")
            for f in container.decode(vs)
        }
    refs_ns = np.concatenate(refs.to_pylist())
    assert len(decoded) == len(source)
    for k in (0, len(source) // 2, len(source) - 1):
        frame = decoded[min(decoded, key=lambda t: abs(t - refs_ns[k]))]
        mad = np.abs(frame.astype(np.int16) - source[k].astype(np.int16)).mean()
        assert mad < 6, f"frame {k} differs from the source by {mad:.1f} on average"


def test_hevc_kept_in_a_file_is_named_with_the_option(plug_session: Path, tmp_path: Path) -> None:
    (log,) = view(plug_session, [0], save=tmp_path / "keep.rrd", phases=False)
    assert {v.method for v in log.videos} == {VideoMethod.STREAM}
    (note,) = [n for n in log.notes if n.startswith("HEVC videos")]
    assert TACTILE in note and "--hevc av1" in note and "tacdata open" in note


def test_hevc_message_packets_become_av1(mcap_episode: Path, tmp_path: Path) -> None:
    schema = load_schema(REPO / "schemas" / "flexiv_intac_mcap.yaml")
    rrd = tmp_path / "mcap_av1.rrd"
    (log,) = view(mcap_episode, save=rrd, schema=schema, phases=False, hevc="av1")
    video = next(v for v in log.videos if v.entity == TACTILE)
    assert (video.method, video.codec) == (VideoMethod.AV1, "hevc")
    reader = next(iter(open_episodes(mcap_episode)))
    _, refs = read_column(rrd, TACTILE, "VideoFrameReference:timestamp")
    assert len(refs) == video.samples == len(reader.frame_times_ns("/cameras/left_wrist_left_tactile"))
