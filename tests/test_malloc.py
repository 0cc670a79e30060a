"""glibc tuning: applied once, skipped when the user tuned malloc or opted out."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

PROBE = "from tacdata.malloc import keep_freed_memory as k; print(k(), k())"


def _probe(**env: str) -> str:
    clean = {
        k: v for k, v in os.environ.items() if not k.startswith("MALLOC_") and k != "TACDATA_MALLOC_TUNING"
    }
    out = subprocess.run(
        [sys.executable, "-c", PROBE], env={**clean, **env}, capture_output=True, text=True, check=True
    )
    return out.stdout.strip()


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc tuning applies on Linux only")
def test_applied_once_on_glibc() -> None:
    assert _probe() == "True True"


def test_respects_opt_out_and_user_tuning() -> None:
    assert _probe(TACDATA_MALLOC_TUNING="0") == "False False"
    assert _probe(MALLOC_TRIM_THRESHOLD_="1000000") == "False False"


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc tuning applies on Linux only")
def test_the_training_decoder_tunes_its_process_and_spawned_workers() -> None:
    """DataLoader workers fault every freshly allocated page in; the training decoder keeps freed
    frame buffers for reuse in its process (forked workers inherit it; spawned ones unpickle it)."""
    probe = (
        "import pickle, tacdata.malloc as m; from tacdata.train.decode import FrameDecoder; "
        "d = FrameDecoder(); a = m._applied; m._applied = None; pickle.loads(pickle.dumps(d)); "
        "print(a, m._applied)"
    )
    clean = {
        k: v for k, v in os.environ.items() if not k.startswith("MALLOC_") and k != "TACDATA_MALLOC_TUNING"
    }
    out = subprocess.run([sys.executable, "-c", probe], env=clean, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "True True"
