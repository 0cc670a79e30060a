"""Where per-episode work runs: this machine (:class:`LocalExecutor`) or a Ray cluster.

Ingest and phases hand their per-episode task to an :class:`Executor`; the task writes its
output to the shared filesystem and returns a small result, yielded in input order.
"""

from __future__ import annotations

from tacdata.errors import ExecutorError
from tacdata.executor.base import Executor
from tacdata.executor.local import LocalExecutor
from tacdata.executor.ray_cluster import RayExecutor

__all__ = ["EXECUTORS", "Executor", "LocalExecutor", "RayExecutor", "make_executor"]

#: Names accepted by ``--executor``.
EXECUTORS = ("local", "ray")


def make_executor(name: str, *, address: str | None = None, workers: int | None = None) -> Executor:
    """The executor called ``name`` (``local`` with ``workers``, or ``ray`` at ``address``)."""
    if name == "local":
        if address is not None:
            raise ExecutorError("--address is for --executor ray; drop it or add --executor ray")
        return LocalExecutor(workers)
    if name == "ray":
        return RayExecutor(address)
    raise ExecutorError(f"unknown executor {name!r}; choose one of {', '.join(EXECUTORS)}")
