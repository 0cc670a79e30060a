"""One synthetic session with known faults, audited once, shared by the audit tests."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.conftest import SMALL

#: Injected tactile delay of each recorded episode (the issue's 0, 3, 6 and 10 frames): the
#: median is 4.5, so exactly the 0s and 10s lie more than 3 frames from it.
DELAYS = (0, 3, 6, 10, 3, 6, 0, 10, 3, 6)
EPISODES = 10  # two tasks x 5: 90% of the episodes is 9, one estimate may miss
FROZEN = ("left_wrist_left_tactile", 1)  # (view, recording index): 4 s of one repeated frame
DEAD = ("left_wrist_right_tactile", 2)  # one constant image all episode


@pytest.fixture(scope="session")
def faulty_session(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Ten small episodes (plug, chip) with injected delays, one frozen and one dead view."""
    from tacdata.synth import SynthConfig, record_session
    from tacdata.synth.faults import FaultKind, TactileFault

    root = tmp_path_factory.mktemp("faulty")
    config = SynthConfig(
        tasks=("plug", "chip"),
        episodes=EPISODES // 2,
        seed=5,
        second_third_view=False,
        tactile_delay_frames=DELAYS,
        tactile_faults=(
            TactileFault(FaultKind.FROZEN, FROZEN[0], FROZEN[1], start_s=0.0, duration_s=4.0),
            TactileFault(FaultKind.DEAD, DEAD[0], DEAD[1]),
        ),
        **{**SMALL, "rgb_size": (64, 96)},
    )
    record_session(root, config, workers=2)
    return root


@pytest.fixture(scope="session")
def faulty_audit(faulty_session: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``faulty_session`` audited (no figures): the output folder."""
    from tacdata.audit import run_audit

    out = tmp_path_factory.mktemp("audit")
    run_audit([faulty_session], out, figures=False, workers=2)
    return out
