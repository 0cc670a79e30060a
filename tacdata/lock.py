"""The one lock every command that writes a dataset takes, on the dataset's resolved path.

``ingest`` and ``phases --write-back`` both rewrite a dataset folder; two of them at once
would lose episodes. Each takes :func:`dataset_lock` on the *resolved* output path (a symlink
and its target are one dataset) for the whole run. The lock is an ``flock`` on a hidden file
beside the dataset (same filesystem, so it holds for every user and host of that folder),
removed when the run ends; ``kill -9`` may leave the file, but never the lock itself (the
kernel drops it with the process), and the next run removes the file when it ends.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import os
from collections.abc import Iterator
from pathlib import Path

from tacdata.errors import DatasetError
from tacdata.outpath import resolve_output

__all__ = ["LOCK_SUFFIX", "dataset_lock", "lock_path"]

#: Name of the lock file beside a dataset ``name``: ``.name`` + this.
LOCK_SUFFIX = ".tacdata-lock"


def lock_path(out: Path) -> Path:
    """The lock file of the dataset folder ``out`` (already resolved)."""
    return out.parent / f".{out.name}{LOCK_SUFFIX}"


@contextlib.contextmanager
def dataset_lock(out: Path) -> Iterator[Path]:
    """Hold the exclusive lock of the dataset ``out`` while the block runs; yields the resolved path.

    Raises:
        DatasetError: Another process holds it, or its folder cannot be created or written.
    """
    path = resolve_output(out, cwd_ok=True)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise DatasetError(f"cannot create the folder of {path} ({exc.strerror})", file=path) from exc
    lock = lock_path(path)
    fd = _acquire(lock, path)
    try:
        yield path
    finally:
        with contextlib.suppress(OSError):
            lock.unlink()  # before unlocking: a waiter on this inode then retries on a new file
        os.close(fd)


def _acquire(lock: Path, out: Path) -> int:
    while True:
        try:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o666)
        except OSError as exc:
            raise DatasetError(
                f"cannot lock {out}: {lock} cannot be created ({exc.strerror}); is its folder writable?",
                file=out,
            ) from exc
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            os.close(fd)
            if exc.errno not in (errno.EAGAIN, errno.EACCES):
                raise DatasetError(f"cannot lock {out} ({exc.strerror})", file=out) from exc
            raise DatasetError(
                f"another tacdata process is writing {out} (lock {lock}); wait for it or stop it",
                file=out,
            ) from exc
        try:
            same = os.fstat(fd).st_ino == lock.stat().st_ino
        except FileNotFoundError:
            same = False
        if same:
            os.ftruncate(fd, 0)
            os.write(fd, f"{os.getpid()}\n".encode())
            return fd
        os.close(fd)  # the holder removed the file as we opened it: lock the new one
