"""LeRobot's default decoder (torchcodec) and ``lerobot-dataset-viz`` on a tacdata dataset.

``tacdata torchcodec`` links the FFmpeg 7 libraries of PyAV's wheel under their plain sonames;
with that folder on ``LD_LIBRARY_PATH`` at process start (what the venv's ``activate`` sets
after ``scripts/bootstrap.sh``), LeRobot's own code runs in fresh processes without system FFmpeg.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from typer.testing import CliRunner

from tacdata.cli.main import app
from tacdata.ingest import IngestResult
from tacdata.video.torchcodec_libs import ACTIVATE_MARK, install, link_libs

_DEFAULT_BACKEND = """
import sys
import numpy as np
from lerobot.datasets.lerobot_dataset import LeRobotDataset
root, key = sys.argv[1], "observation.images.canvas"
ds = LeRobotDataset("t/default", root=root, video_backend=None)  # LeRobot's default backend
ref = LeRobotDataset("t/pyav", root=root, video_backend="pyav")
worst = 0.0
for i in (0, len(ds) // 2, len(ds) - 1):
    a, b = ds[i][key].numpy(), ref[i][key].numpy()
    worst = max(worst, float(np.abs(a - b).max()))
print(ds.video_backend, worst)
"""


def _env(folder: Path) -> dict[str, str]:
    env = dict(os.environ, HF_HUB_OFFLINE="1")
    env["LD_LIBRARY_PATH"] = os.pathsep.join(p for p in (str(folder), env.get("LD_LIBRARY_PATH")) if p)
    return env


def _run_with_libs(command: list[str], folder: Path) -> subprocess.CompletedProcess[str]:
    """``command`` in a fresh process with only ``folder`` added to the library path."""
    return subprocess.run(
        command, env=_env(folder), capture_output=True, text=True, timeout=300, check=False
    )


def test_lerobot_default_backend_and_dataset_viz_on_ingested_dataset(
    full_dataset: tuple[Path, IngestResult], tmp_path: Path
) -> None:
    root, _ = full_dataset
    folder = link_libs(tmp_path / "ffmpeg")
    assert (folder / "libavutil.so.59").resolve().parent.name == "av.libs"
    run = _run_with_libs([sys.executable, "-c", _DEFAULT_BACKEND, str(root)], folder)
    assert run.returncode == 0, run.stderr[-3000:]
    backend, worst = run.stdout.split()
    assert backend == "torchcodec" and float(worst) <= 1 / 255 + 1e-6
    viz = Path(sys.executable).with_name("lerobot-dataset-viz")
    out = tmp_path / "viz"
    args = ["--repo-id", "t/viz", "--root", str(root), "--episode-index", "0", "--save", "1"]
    run = _run_with_libs([str(viz), *args, "--output-dir", str(out), "--num-workers", "0"], folder)
    assert run.returncode == 0, run.stderr[-3000:]
    (rrd,) = out.glob("*.rrd")
    assert rrd.stat().st_size > 10_000


def test_install_adds_the_folder_to_activate_once(tmp_path: Path) -> None:
    venv = tmp_path / "venv"
    (venv / "bin").mkdir(parents=True)
    (venv / "bin" / "activate").write_text("# activate\n")
    folder = install(venv)
    install(venv)
    text = (venv / "bin" / "activate").read_text()
    assert text.count(ACTIVATE_MARK) == 1 and f'LD_LIBRARY_PATH="{folder}' in text
    result = CliRunner().invoke(app, ["torchcodec", "--no-check"])
    assert result.exit_code == 0 and "export LD_LIBRARY_PATH=" in result.output
