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

__all__ = ["LOCK_SUFFIX", "dataset_lock", "lock_path", "resolve_output"]

#: Name of the lock file beside a dataset ``name``: ``.name`` + this.
LOCK_SUFFIX = ".tacdata-lock"
#: Characters LeRobot's video concatenation (an ffconcat list of quoted paths) cannot carry.
_UNSAFE = {"'", "\n", "\r", "\t", "\0"}


def resolve_output(out: Path, *, cwd_ok: bool = False) -> Path:
    """The absolute, symlink-free path of an output folder, checked for what breaks writing.

    Raises:
        DatasetError: The path is the current folder (or holds it), has a character the
            video writer cannot carry, or its parent is a file, missing rights or read-only.
    """
    raw = str(out)
    bad = sorted({c for c in raw if c in _UNSAFE or ord(c) < 32})
    if bad:
        shown = ", ".join(repr(c) for c in bad)
        raise DatasetError(
            f"output path {raw!r} contains {shown}, which LeRobot's video writer cannot handle; "
            "choose another --out",
            file=raw,
        )
    path = Path(os.path.realpath(Path(out).expanduser()))
    here = Path.cwd().resolve()
    if not cwd_ok and (path == here or path in here.parents):
        raise DatasetError(
            f"output {out} is the current folder or holds it; name a new folder, e.g. --out ./dataset",
            file=path,
        )
    if path.exists() and not path.is_dir():
        raise DatasetError(f"output {path} exists and is not a folder; choose another --out", file=path)
    for parent in path.parents:
        if parent.exists():
            if not parent.is_dir():
                raise DatasetError(
                    f"cannot create output {path}: {parent} is a file, not a folder; choose another --out",
                    file=path,
                )
            break
    if path.exists() and not os.access(path, os.W_OK | os.X_OK):
        raise DatasetError(f"output {path} is read-only; make it writable or choose another --out", file=path)
    return path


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
