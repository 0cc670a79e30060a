"""Make appended episodes visible all at once, so ``kill -9`` never exposes a partial episode.

LeRobot writes into the dataset folder in place (open parquet writers, growing videos,
``info.json`` rewritten per episode); a crash leaves a folder that does not load. tacdata
instead appends into a *working copy* beside the output: existing data, video and episode
files are hard links (LeRobot never rewrites them: a resumed writer starts new files), the
small metadata files that it does rewrite are copied. The working copy is then swapped with
the output in one atomic ``renameat2(RENAME_EXCHANGE)``; where the filesystem lacks it, two
renames with recovery on the next run. At every instant the output is a complete dataset.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import errno
import os
import shutil
from pathlib import Path

from tacdata import interrupt
from tacdata.errors import DatasetError

__all__ = ["Transaction", "exchange", "sidecar"]

#: Dataset subfolders whose files LeRobot never rewrites once written (safe to hard-link).
_IMMUTABLE = ("data", "videos", "meta/episodes")
_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def sidecar(out: Path, what: str) -> Path:
    """A hidden path beside ``out`` (same filesystem), e.g. ``.name.tacdata-txn``."""
    return out.parent / f".{out.name}.tacdata-{what}"


def _renameat2() -> object | None:
    name = ctypes.util.find_library("c")
    try:
        libc = ctypes.CDLL(name or "libc.so.6", use_errno=True)
        return libc.renameat2
    except (OSError, AttributeError):
        return None


def exchange(a: Path, b: Path) -> bool:
    """Atomically swap two paths; ``False`` when the OS or filesystem cannot."""
    fn = _renameat2()
    if fn is None:
        return False
    rc = fn(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE)  # type: ignore[operator]
    if rc == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.EINVAL, errno.ENOSYS, errno.EOPNOTSUPP, errno.EXDEV):
        return False
    raise DatasetError(f"cannot swap {a} into place ({os.strerror(err)})", file=b)


class Transaction:
    """A working copy of ``out`` that is swapped in on :meth:`commit`.

    Args:
        out: The dataset folder.
        fresh: Start from an empty dataset (``--overwrite``) instead of a copy of ``out``.
    """

    def __init__(self, out: Path, *, fresh: bool = False) -> None:
        self.out = Path(out)
        self.work = sidecar(self.out, "txn")
        self.old = sidecar(self.out, "old")
        self.fresh = fresh

    @staticmethod
    def recover(out: Path) -> None:
        """Finish or undo a swap interrupted between its two renames; drop stale copies."""
        old = sidecar(out, "old")
        if old.exists() and not out.exists():
            old.replace(out)
        for stale in (old, sidecar(out, "txn")):
            if stale.exists():
                shutil.rmtree(stale)

    def begin(self) -> Path:
        """Prepare the working copy and return its path (absent when the dataset is new)."""
        if self.work.exists():
            shutil.rmtree(self.work)
        if self.out.exists() and not self.fresh:
            _clone(self.out, self.work)
        return self.work

    def commit(self) -> None:
        """Swap the working copy in; afterwards ``out`` holds it and the old copy is gone.

        SIGINT/SIGTERM arriving during the swap stop the command once it is done
        (:func:`tacdata.interrupt.deferred`), never between its renames.
        """
        if not self.work.exists():
            raise DatasetError("nothing to commit: the working copy is missing", file=self.work)
        with interrupt.deferred():
            if not self.out.exists():
                self.work.replace(self.out)
            elif exchange(self.work, self.out):
                shutil.rmtree(self.work)
            else:
                self.out.replace(self.old)
                self.work.replace(self.out)
                shutil.rmtree(self.old)
            self.fresh = False

    def abort(self) -> None:
        """Drop the working copy; ``out`` is untouched."""
        if self.work.exists():
            shutil.rmtree(self.work)


def _clone(src: Path, dst: Path) -> None:
    for dirpath, _dirs, files in os.walk(src):
        rel = Path(dirpath).relative_to(src)
        (dst / rel).mkdir(parents=True, exist_ok=True)
        immutable = any(rel.as_posix() == p or rel.as_posix().startswith(p + "/") for p in _IMMUTABLE)
        for name in files:
            s, d = Path(dirpath) / name, dst / rel / name
            if immutable:
                try:
                    os.link(s, d)
                    continue
                except OSError:
                    pass
            shutil.copy2(s, d)
