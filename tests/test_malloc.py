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
