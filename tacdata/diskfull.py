"""Disk full, a quota or a file size limit: one family of ``OSError``, one message, the run stops.

ENOSPC (no space left), EDQUOT (quota exceeded) and EFBIG (file too large: ``ulimit -f`` or
the filesystem's largest file) all mean that nothing more can be written where the output
goes. No episode is to blame, so a run stops at the first one, whatever ``--keep-going``
says, after dropping what it had not committed; a rerun once there is room resumes.
"""

from __future__ import annotations

import errno
import re
from pathlib import Path

from tacdata.errors import StorageFullError

__all__ = ["FULL_ERRNOS", "is_storage_full", "storage_full_error"]

#: The errno values that mean the output's storage is full.
FULL_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EFBIG})


#: numpy's error for a short ``fwrite`` (``np.save``): no errno, and only a full disk or a
#: file size limit makes a write to a regular file come up short.
_SHORT_WRITE = re.compile(r"^\d+ requested and \d+ written$")


def is_storage_full(exc: BaseException) -> bool:
    """Whether ``exc`` says the storage is full (PyAV and pyarrow keep the errno in the text)."""
    if not isinstance(exc, OSError):
        return False
    text = str(exc)
    return (
        exc.errno in FULL_ERRNOS
        or any(f"[Errno {n}]" in text for n in FULL_ERRNOS)
        or bool(_SHORT_WRITE.match(text))
    )


def storage_full_error(exc: OSError, *, out: Path, episode: str | None = None) -> StorageFullError:
    """The one-line error of a run writing ``out`` (the file when ``exc`` names none) that ran out of room."""
    return StorageFullError(
        f"out of storage space ({exc.strerror or exc}: the disk is full, or a quota or file size limit "
        "was reached); nothing this run wrote since its last commit was kept; free space and rerun "
        "the same command to resume",
        file=exc.filename or out,
        episode=episode,
    )
