"""Run per-episode tasks as Ray tasks on an existing cluster or on one started on this machine.

Each task writes its own output (a staged episode, a shard) to the filesystem every node
shares and returns something small, so no video passes through Ray's object store. At most
``max_in_flight`` tasks are queued at a time, and a task whose worker process or node died
is run again up to ``max_retries`` times (Ray's task retries; the task functions are
idempotent: they start over from their inputs and overwrite partial output).
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Generator, Sequence
from typing import Any, TypeVar

from tacdata.errors import ExecutorError, TacdataError
from tacdata.executor import progress
from tacdata.executor.base import Executor
from tacdata.executor.progress import ProgressSink

__all__ = ["LOCAL_CLUSTER_ENV", "RayExecutor", "local_cluster_env"]

T = TypeVar("T")
R = TypeVar("R")

#: Environment of a cluster started on this machine: the node resolves its IP to 127.0.0.1
#: (Ray otherwise binds the first network interface), and no usage statistics are sent.
LOCAL_CLUSTER_ENV = {"RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0", "RAY_USAGE_STATS_ENABLED": "0"}


def local_cluster_env() -> None:
    """Make a Ray cluster started from this process bind loopback only (before ``import ray``)."""
    os.environ.update(LOCAL_CLUSTER_ENV)
    if "ray" in sys.modules:  # imported already: the constant was read at import time
        from ray._private import ray_constants

        ray_constants.ENABLE_RAY_CLUSTER = False


def _call(fn: Callable[[Any], Any], item: Any) -> tuple[Any, list[Any]]:
    """The Ray task: one item through the per-episode function, and the progress it reported."""
    events: list[Any] = []
    return progress.call_reporting(fn, item, events.append), events


class RayExecutor(Executor):
    """Per-episode tasks on a Ray cluster, results yielded in input order.

    Args:
        address: Cluster to join (``auto``, ``HOST:PORT`` or ``ray://HOST:PORT``); ``None``
            joins the cluster this process is connected to already, or starts one on this
            machine (loopback only).
        max_in_flight: Tasks submitted and not finished at any time (default: twice the
            cluster's CPUs divided by ``cpus_per_task``).
        max_retries: Times a task is rerun after its worker process or node died.
        cpus_per_task: CPUs Ray reserves for each task.
        num_cpus: CPUs of a cluster started here (default: all of this machine's).
    """

    name = "ray"

    def __init__(
        self,
        address: str | None = None,
        *,
        max_in_flight: int | None = None,
        max_retries: int = 3,
        cpus_per_task: float = 1.0,
        num_cpus: int | None = None,
    ) -> None:
        if max_in_flight is not None and max_in_flight < 1:
            raise ExecutorError(f"max_in_flight must be at least 1 task, got {max_in_flight}")
        if max_retries < 0:
            raise ExecutorError(f"max_retries must be 0 or more, got {max_retries}")
        self.address = address
        self.max_in_flight = max_in_flight
        self.max_retries = max_retries
        self.cpus_per_task = cpus_per_task
        self.num_cpus = num_cpus
        self._owns = False
        self._task: Any = None

    def _connect(self) -> Any:
        """The ``ray`` module, connected (joining or starting a cluster on first use)."""
        if self.address is None and "ray" not in sys.modules:
            local_cluster_env()
        import ray

        if not ray.is_initialized():
            if self.address is None:
                local_cluster_env()
            kwargs: dict[str, Any] = {"address": self.address, "logging_level": "WARNING"}
            if self.address is None:
                kwargs.update(num_cpus=self.num_cpus, include_dashboard=False)
            try:
                ray.init(**kwargs)
            except (ConnectionError, RuntimeError, ValueError) as exc:
                raise ExecutorError(
                    f"cannot connect to the Ray cluster at {self.address or 'a new local cluster'} ({exc}); "
                    "start it with `ray start --head` and pass its address (HOST:6379) with --address"
                ) from exc
            self._owns = True
        if self._task is None:
            self._task = ray.remote(_call).options(
                max_retries=self.max_retries, retry_exceptions=False, num_cpus=self.cpus_per_task
            )
        return ray

    def map(
        self, fn: Callable[[T], R], items: Sequence[T], *, on_progress: ProgressSink | None = None
    ) -> Generator[R, None, None]:
        """``fn(item)`` per item as Ray tasks; in input order, at most ``max_in_flight`` queued.

        A task's progress events reach ``on_progress`` when the task finishes.
        """
        if not items:
            return
        ray = self._connect()
        limit = self.max_in_flight or max(
            1, int(2 * ray.cluster_resources().get("CPU", 1) / self.cpus_per_task)
        )
        fn_ref = ray.put(fn)
        pending: dict[Any, int] = {}
        done: dict[int, R] = {}
        submitted = yielded = 0
        try:
            while yielded < len(items):
                # bound both the queued tasks and the finished results waiting for an earlier one
                while submitted < len(items) and len(pending) < limit and submitted - yielded < 4 * limit:
                    pending[self._task.remote(fn_ref, items[submitted])] = submitted
                    submitted += 1
                ready, _ = ray.wait(list(pending), num_returns=1)
                for ref in ready:
                    index = pending.pop(ref)
                    done[index], events = self._result(ray, ref, index)
                    if on_progress is not None:
                        for event in events:
                            on_progress(event)
                while yielded in done:
                    yield done.pop(yielded)
                    yielded += 1
        finally:
            for ref in pending:
                ray.cancel(ref)

    def _result(self, ray: Any, ref: Any, index: int) -> tuple[Any, list[Any]]:
        from ray.exceptions import RayError, RayTaskError

        try:
            result: tuple[Any, list[Any]] = ray.get(ref)
            return result
        except RayTaskError as exc:
            cause = getattr(exc, "cause", None)
            if isinstance(cause, TacdataError):
                raise cause from None
            raise ExecutorError(f"task {index} raised on the cluster: {exc}") from exc
        except RayError as exc:
            raise ExecutorError(
                f"task {index} was lost after {self.max_retries} retries ({type(exc).__name__}: {exc}); "
                "its worker or node kept dying: check memory on the nodes (`ray status`, the Ray logs) "
                "or raise --max-retries"
            ) from exc

    def close(self) -> None:
        """Shut down the cluster connection if this executor opened it."""
        if self._owns:
            import ray

            ray.shutdown()
            self._owns = False
        self._task = None
