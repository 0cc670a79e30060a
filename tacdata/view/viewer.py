"""Start the native rerun viewer with what it needs to play every stream tacdata logs.

rerun 0.26's native viewer decodes AV1 itself but hands H.264 and H.265 ``VideoStream``s to
an ``ffmpeg`` executable it finds on ``PATH``; without one every such panel shows "Failed to
decode video". tacdata depends on ``imageio-ffmpeg``, whose wheel ships a static ffmpeg
binary; the viewer gets a ``PATH`` whose first entry is a folder holding an ``ffmpeg`` link to
it (the binary's own file name is versioned, the viewer looks for ``ffmpeg``). An ``ffmpeg``
already on the user's ``PATH`` wins, so a system install keeps being used.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path

from tacdata.errors import TacdataError

__all__ = ["ffmpeg_folder", "open_recording", "rerun_executable", "spawn_viewer", "viewer_env"]


def ffmpeg_folder() -> Path | None:
    """A folder whose ``ffmpeg`` the viewer can run: ``None`` when ``PATH`` already has one.

    Raises:
        TacdataError: No ``ffmpeg`` on ``PATH`` and the ``imageio-ffmpeg`` binary is missing.
    """
    if shutil.which("ffmpeg"):
        return None
    try:
        import imageio_ffmpeg

        binary = Path(imageio_ffmpeg.get_ffmpeg_exe())
    except (ImportError, RuntimeError) as exc:
        raise TacdataError(
            f"no ffmpeg for the rerun viewer's H.264/H.265 videos ({exc}); install tacdata's "
            "dependencies (`pip install imageio-ffmpeg`) or put an ffmpeg executable on PATH"
        ) from exc
    for base in _link_bases():
        folder = base / f"ffmpeg-{_slug(binary)}"
        link = folder / ("ffmpeg.exe" if sys.platform == "win32" else "ffmpeg")
        try:
            folder.mkdir(parents=True, exist_ok=True)
            if link.resolve() != binary.resolve():
                tmp = folder / f".ffmpeg.{os.getpid()}"
                tmp.unlink(missing_ok=True)
                try:
                    tmp.symlink_to(binary)
                except OSError:  # no symlinks (Windows without developer mode): copy
                    shutil.copy2(binary, tmp)
                tmp.replace(link)
            return folder
        except OSError:
            continue
    raise TacdataError(f"cannot place an ffmpeg link for the rerun viewer in {_link_bases()[0]}")


def viewer_env(base: dict[str, str] | None = None) -> dict[str, str]:
    """``base`` (default: this process's environment) with the viewer's ffmpeg first on ``PATH``."""
    env = dict(os.environ if base is None else base)
    folder = ffmpeg_folder()
    if folder is not None:
        env["PATH"] = os.pathsep.join([str(folder), env.get("PATH", "")])
    return env


def rerun_executable() -> Path:
    """The rerun viewer binary of the installed ``rerun-sdk`` (else ``rerun`` on ``PATH``)."""
    try:
        import rerun_cli

        binary = Path(rerun_cli.__file__).parent / ("rerun.exe" if sys.platform == "win32" else "rerun")
        if binary.is_file():
            return binary
    except ImportError:
        pass
    found = shutil.which("rerun")
    if found is None:
        raise TacdataError("the rerun viewer is not installed; `pip install rerun-sdk` (tacdata pins it)")
    return Path(found)


def spawn_viewer(port: int, *, memory_limit: str = "75%") -> None:
    """Start a native viewer listening for gRPC on ``port`` (returns once it accepts data)."""
    import rerun_bindings

    env = viewer_env()
    rerun_bindings.spawn(
        port=port,
        memory_limit=memory_limit,
        executable_path=str(rerun_executable()),
        extra_env=[("PATH", env["PATH"])],
    )


def open_recording(files: Sequence[Path], *, extra_args: Sequence[str] = ()) -> int:
    """Run the native viewer on ``.rrd`` files in the foreground; its exit status.

    On POSIX this process becomes the viewer (``exec``), so signals and the exit status are
    the viewer's own and no parent is left behind.

    Raises:
        TacdataError: A file does not exist.
    """
    for f in files:
        if not Path(f).is_file():
            raise TacdataError(f"{f}: no such recording; write one with `tacdata view SOURCE --save {f}`")
    command = [str(rerun_executable()), *map(str, files), *extra_args]
    env = viewer_env()
    if os.name == "posix":
        sys.stdout.flush()
        sys.stderr.flush()
        os.execve(command[0], command, env)
    try:
        return subprocess.call(command, env=env)
    except KeyboardInterrupt:
        return 130


def _link_bases() -> list[Path]:
    cache = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return [Path(cache) / "tacdata", Path(tempfile.gettempdir()) / "tacdata"]


def _slug(binary: Path) -> str:
    """Name of the link folder: one per ffmpeg binary (its file name carries the version)."""
    return binary.name.removeprefix("ffmpeg-").replace(os.sep, "_")
