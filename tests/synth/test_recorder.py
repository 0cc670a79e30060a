"""The synthetic rig writes real, decodable sessions whose signals match their ground truth."""

from __future__ import annotations

import json
from pathlib import Path

import av
import numpy as np
import polars as pl
import pytest

from tacdata.synth import PRESETS, SynthConfig, record_session
from tacdata.synth.gripper import make_profile
from tacdata.synth.recorder import RGB_CAMERAS, TACTILE_CAMERAS
from tests.conftest import SMALL


def _truth(root: Path) -> dict:
    return json.loads((root / "ground_truth.json").read_text())["episodes"]


def test_layout_is_the_flexiv_layout(raw_session: Path) -> None:
    truth = _truth(raw_session)
    assert len(truth) == 5
    for name, t in truth.items():
        ep = raw_session / name
        assert name.startswith("2025-01-15/operator_a/episode_")
        meta = json.loads((ep / "metadata.json").read_text())
        assert meta["language_instruction"] == PRESETS[t["task"]].instruction
        for cam in (*RGB_CAMERAS, *TACTILE_CAMERAS):
            assert (ep / f"observation.image.{cam}" / "video.mp4").is_file()
            ts = pl.read_csv(ep / f"observation.image.{cam}" / "timestamps.csv")
            assert ts.columns == ["frame_index", "timestamp_ns"]
            assert ts.height == t["frames"] - len(t["dropped_frames"][cam])
            assert (ts["timestamp_ns"].diff().drop_nulls() > 0).all()
        joints = pl.read_csv(ep / "observation.state.joint_position" / "data.csv")
        assert joints.columns == ["timestamp_ms", *[f"j{i}" for i in range(1, 8)], "gripper"]
        assert joints.height == t["frames"]
        assert joints["gripper"].min() > 0.0 and joints["gripper"].max() < 0.1  # metres
        eef = pl.read_csv(ep / "observation.state.eef_pose" / "data.csv")
        assert eef.columns == ["timestamp_ms", "x", "y", "z", "r1", "r2", "r3", "r4", "r5", "r6", "gripper"]
        act = pl.read_csv(ep / "actions.eef_pose" / "data.csv")
        assert act.columns[-1] == "gripper.pos" and act["gripper.pos"].max() <= 1.0
        assert eef.height == act.height == t["frames"]


def test_videos_decode_with_pyav_and_tactile_keyframes_every_120(raw_session: Path) -> None:
    for name, t in _truth(raw_session).items():
        ep = raw_session / name
        for cam in TACTILE_CAMERAS:
            with av.open(str(ep / f"observation.image.{cam}" / "video.mp4")) as c:
                stream = c.streams.video[0]
                assert stream.codec_context.name == "hevc"
                assert (stream.codec_context.height, stream.codec_context.width) == SMALL["tactile_size"]
                keys = [i for i, f in enumerate(c.decode(stream)) if f.key_frame]
            assert keys == list(range(0, t["frames"], 120))
        with av.open(str(ep / "observation.image.third_view" / "video.mp4")) as c:
            assert c.streams.video[0].codec_context.name == "h264"
            n = sum(1 for _ in c.decode(video=0))
        assert n == t["frames"] - len(t["dropped_frames"]["third_view"])


def test_tactile_bitrate_is_drawn_per_episode(raw_session: Path) -> None:
    rates = [t["tactile_bitrate_kbps"] for t in _truth(raw_session).values()]
    assert all(25 <= r <= 152 for r in rates)
    assert len(set(rates)) == len(rates)


def _median5(w: np.ndarray) -> np.ndarray:
    padded = np.concatenate([[w[0]] * 2, w, [w[-1]] * 2])
    return np.array([np.median(padded[i : i + 5]) for i in range(len(w))])


def test_profiles_have_staircases_partial_reopenings_and_exact_holds() -> None:
    pauses = 0
    for seed in range(12):
        for preset in PRESETS.values():
            p = make_profile(preset, fps=30, rng=np.random.default_rng(seed))
            pauses += len(p.staircase_pauses)
            wf = _median5(p.width_mm)
            for s, e in p.holds:
                assert e - s >= 15
                # Flat (below 10 mm/s) inside the hold, moving on both sides.
                v = np.abs(np.diff(wf)) * 30
                assert v[s : e - 1].max() <= 10 + 1e-9 or p.twitches
                assert v[s - 2] > 10 and v[e - 1] > 10
            if preset.objects > 1:
                assert len(p.partial_reopens) == preset.objects - 1
                for _a, b in p.partial_reopens:
                    assert p.command_mm[b] < p.command_mm[0] - 5  # reopened only partway
            for a, b in p.staircase_pauses:
                assert 6 <= b - a <= 31
                assert p.command_mm[b + 2] < p.command_mm[b - 1]  # closing continues
            assert len(p.holds) == preset.objects
            assert all(s <= on + 10 and on < s for on, (s, _e) in zip(p.contact_onsets, p.holds, strict=True))
    assert pauses > 10


def test_tactile_changes_at_contact_not_in_free_space(raw_session: Path) -> None:
    from tacdata.video import iter_decoded

    for name, t in _truth(raw_session).items():
        video = raw_session / name / "observation.image.left_wrist_left_tactile" / "video.mp4"
        frames = [f.image.astype(np.float32) for f in iter_decoded(video)]
        d = np.array([np.abs(frames[i] - frames[i - 1]).mean() for i in range(1, len(frames))])
        keys = set(range(0, t["frames"], 120))
        ok = np.array([i not in keys and i - 1 not in keys for i in range(1, len(frames))])
        onset = t["contact_onsets"][0]
        near = d[max(0, onset - 3) : onset + 4][ok[max(0, onset - 3) : onset + 4]].max()
        free = np.median(d[: onset - 10][ok[: onset - 10]])
        assert near > 3 * free, (name, near, free)


def test_deterministic_from_seed(tmp_path: Path) -> None:
    cfg = SynthConfig(tasks=("card",), episodes=1, seed=11, **SMALL)
    a = record_session(tmp_path / "a", cfg)
    b = record_session(tmp_path / "b", cfg)
    assert a[0] == b[0]
    rel = "2025-01-15/operator_a/episode_0000/observation.state.joint_position/data.csv"
    assert (tmp_path / "a" / rel).read_bytes() == (tmp_path / "b" / rel).read_bytes()


def test_appends_episodes_and_merges_ground_truth(tmp_path: Path) -> None:
    cfg = SynthConfig(tasks=("chip",), episodes=1, seed=1, **SMALL)
    record_session(tmp_path, cfg)
    record_session(tmp_path, cfg)
    assert sorted(_truth(tmp_path)) == [
        "2025-01-15/operator_a/episode_0000",
        "2025-01-15/operator_a/episode_0001",
    ]


def test_unknown_task_fails_before_writing(tmp_path: Path) -> None:
    from tacdata.errors import TacdataError

    with pytest.raises(TacdataError, match="unknown task preset 'cup'; choose one of: bottle, card"):
        record_session(tmp_path / "x", SynthConfig(tasks=("cup",), **SMALL))
    assert not (tmp_path / "x").exists()
