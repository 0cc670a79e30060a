"""Named fault points: a test holds or kills a command at an exact point, without sleeping.

Commands call :func:`fault_point` at the stages a crash or a race matters (see
:data:`POINTS`). Outside tests it costs one environment lookup. ``TACDATA_FAULTS`` lists
``point=action`` pairs, comma-separated:

- ``kill``: ``SIGKILL`` this process at the point (a crash as hard as ``kill -9``);
- ``hold``: create ``$TACDATA_FAULT_DIR/<point>.<pid>.reached``, then wait until
  ``<point>.release`` exists there (at most ``TACDATA_FAULT_HOLD_S`` seconds, default 60).
"""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

__all__ = ["POINTS", "fault_point"]

#: Every point a command passes, in the order a run meets them.
POINTS = (
    "ingest.stage",  # a worker starts staging an episode (in the worker process)
    "ingest.locked",  # ingest holds the output lock, nothing written yet
    "ingest.staged",  # an episode is staged, before it is appended
    "ingest.appended",  # an episode is in the working copy, not yet visible
    "ingest.commit",  # the working copy is complete, before the swap
    "ingest.committed",  # the swap is done, before the staging folder is removed
    "writeback.locked",  # phases --write-back holds the dataset lock, nothing written yet
    "writeback.commit",  # the new copy is complete, before the swap
)


def fault_point(name: str) -> None:
    """Kill or hold this process here when ``TACDATA_FAULTS`` names ``name``."""
    spec = os.environ.get("TACDATA_FAULTS")
    if not spec:
        return
    actions = dict(item.split("=", 1) for item in spec.split(",") if "=" in item)
    action = actions.get(name)
    if action == "kill":
        os.kill(os.getpid(), signal.SIGKILL)
    elif action == "hold":
        _hold(name)


def _hold(name: str) -> None:
    folder = Path(os.environ.get("TACDATA_FAULT_DIR", "."))
    (folder / f"{name}.{os.getpid()}.reached").write_text(str(os.getpid()))
    deadline = time.monotonic() + float(os.environ.get("TACDATA_FAULT_HOLD_S", "60"))
    release = folder / f"{name}.release"
    while not release.exists() and time.monotonic() < deadline:
        time.sleep(0.01)
