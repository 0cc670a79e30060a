"""FFmpeg for torchcodec, LeRobot's default decoder, from the libraries in PyAV's wheel.

torchcodec links against FFmpeg's shared libraries by their plain sonames
(``libavutil.so.59``, ...) and ships none; PyAV's wheel bundles FFmpeg 7 under hashed names
(``av.libs/libavutil-a63ffd27.so.59.39.100``) that reference each other by those hashed
names. A folder of symlinks, one per bundled library under its own name plus one per FFmpeg
library under its plain soname, on ``LD_LIBRARY_PATH`` when a process starts, lets torchcodec's
FFmpeg 7 core load, and the process keeps one copy of each library (PyAV and torchcodec share
them). The dynamic loader reads ``LD_LIBRARY_PATH`` only at process start, so the folder goes
into the virtual environment's ``activate`` script (``scripts/bootstrap.sh`` runs
``tacdata torchcodec --install``). Without it tacdata decodes with PyAV (``video_backend="pyav"``).
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

from tacdata.errors import TacdataError

__all__ = ["ACTIVATE_MARK", "export_line", "install", "libs_folder", "link_libs", "torchcodec_loads"]

#: The FFmpeg libraries torchcodec's core needs.
_FFMPEG = ("avutil", "avcodec", "avformat", "avdevice", "avfilter", "swscale", "swresample")
#: Marks the line ``install`` adds to ``bin/activate`` (so it is added once).
ACTIVATE_MARK = "# tacdata: FFmpeg for torchcodec"


def libs_folder(prefix: Path | None = None) -> Path:
    """Where the symlinks live: ``<venv>/lib/tacdata-ffmpeg``."""
    return Path(prefix or sys.prefix) / "lib" / "tacdata-ffmpeg"


def _bundled() -> Path:
    import av

    folder = Path(av.__file__).resolve().parent.parent / "av.libs"
    if not folder.is_dir():
        raise TacdataError(f"PyAV's wheel has no bundled libraries at {folder} (a PyAV built from source?)")
    return folder


def link_libs(folder: Path | None = None) -> Path:
    """Create (or refresh) the symlink folder; returns it.

    Raises:
        TacdataError: PyAV's wheel lacks a bundled FFmpeg library.
    """
    folder = folder or libs_folder()
    folder.mkdir(parents=True, exist_ok=True)
    bundled = _bundled()
    links: dict[str, Path] = {lib.name: lib for lib in bundled.iterdir() if ".so" in lib.name}
    for name in _FFMPEG:
        found = [lib for lib in links.values() if re.fullmatch(rf"lib{name}-[0-9a-f]+\.so\.\d+.*", lib.name)]
        if not found:
            raise TacdataError(f"PyAV's wheel bundles no lib{name} (looked in {bundled})")
        major = found[0].name.split(".so.")[1].split(".")[0]
        links[f"lib{name}.so.{major}"] = found[0]
    for name, target in links.items():
        link = folder / name
        if link.is_symlink() or link.exists():
            if link.is_symlink() and link.readlink() == target:
                continue
            link.unlink()
        link.symlink_to(target)
    return folder


def torchcodec_loads(folder: Path | None = None, *, timeout_s: float = 120.0) -> tuple[bool, str]:
    """Whether torchcodec's core loads in a fresh process with ``folder`` on the library path.

    Returns ``(loads, why)``: the last line of torchcodec's error when it does not.
    """
    env = dict(os.environ)
    if folder is not None:
        env["LD_LIBRARY_PATH"] = os.pathsep.join(p for p in (str(folder), env.get("LD_LIBRARY_PATH")) if p)
    code = "import torchcodec.decoders"
    run = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=timeout_s, check=False
    )
    if run.returncode == 0:
        return True, ""
    lines = [line for line in run.stderr.splitlines() if line.strip()]
    return False, lines[-1] if lines else f"exit code {run.returncode}"


def export_line(folder: Path) -> str:
    """The shell line that puts ``folder`` first on ``LD_LIBRARY_PATH``."""
    return f'export LD_LIBRARY_PATH="{folder}${{LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}}"'


def install(prefix: Path | None = None) -> Path:
    """Link the libraries and put their folder on ``LD_LIBRARY_PATH`` in ``<venv>/bin/activate``.

    Returns the folder. Idempotent.
    """
    root = Path(prefix or sys.prefix)
    folder = link_libs(libs_folder(root))
    activate = root / "bin" / "activate"
    if activate.is_file() and ACTIVATE_MARK not in activate.read_text():
        with activate.open("a") as fh:
            fh.write(f"\n{ACTIVATE_MARK}\n{export_line(folder)}\n")
    return folder
