"""``lerobot-train``'s data loading, and two steps of ``lerobot-train`` itself, on a tacdata dataset.

LeRobot 0.4.4's own training path in a fresh process, with its default video backend
(torchcodec, loadable through ``tacdata torchcodec``'s folder of PyAV's FFmpeg libraries):
the ``TrainPipelineConfig`` that ``lerobot-train``'s arguments parse to (ACT: its action-chunk
delta timestamps, pretrained backbone off, offline), ``make_dataset`` on it and a
``DataLoader`` batch built as ``lerobot-train`` builds it (worker processes decode), then the
``lerobot-train`` command itself (its console-script entry point, ``lerobot_train.main``, with
the same arguments) for two optimiser steps on CPU. The ACT model is shrunk to keep it fast.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

from tacdata.dataset import TacdataDataset
from tacdata.ingest import IngestResult
from tacdata.video.torchcodec_libs import link_libs

CHUNK = 4
BATCH = 2

#: ``lerobot-train``'s command line (ACT shrunk: a 32-wide transformer; ResNet-18 untrained).
ARGS = (
    "--dataset.repo_id=t/tacdata",
    "--policy.type=act",
    "--policy.device=cpu",
    "--policy.pretrained_backbone_weights=null",
    "--policy.push_to_hub=false",
    f"--policy.chunk_size={CHUNK}",
    f"--policy.n_action_steps={CHUNK}",
    "--policy.dim_model=32",
    "--policy.dim_feedforward=64",
    "--policy.n_heads=2",
    "--policy.n_encoder_layers=1",
    "--policy.n_decoder_layers=1",
    "--policy.n_vae_encoder_layers=1",
    "--policy.latent_dim=8",
    "--steps=2",
    f"--batch_size={BATCH}",
    "--num_workers=2",
    "--log_freq=1",
    "--eval_freq=0",
    "--save_checkpoint=false",
    "--wandb.enable=false",
)

_TRAIN = """
import json, sys
import draccus
import torch
from lerobot.configs.train import TrainPipelineConfig
from lerobot.datasets.factory import make_dataset
from lerobot.scripts import lerobot_train

out, args = sys.argv[1], sys.argv[2:]
# the configuration lerobot-train parses from these arguments, and its data path
cfg = draccus.parse(config_class=TrainPipelineConfig, args=[*args, f"--output_dir={out}/loader"])
cfg.validate()
dataset = make_dataset(cfg)
# as lerobot-train builds it (ACT has no drop_n_last_frames: shuffled, no sampler)
loader = torch.utils.data.DataLoader(
    dataset, num_workers=cfg.num_workers, batch_size=cfg.batch_size, shuffle=True,
    pin_memory=False, drop_last=False, prefetch_factor=2,
)
batch = next(iter(loader))
canvas = batch["observation.images.canvas"]
print(json.dumps({
    "backend": dataset.video_backend,
    "delta_timestamps": dataset.delta_timestamps,
    "shapes": {k: list(v.shape) for k, v in batch.items() if isinstance(v, torch.Tensor)},
    "index": batch["index"].tolist(),
    "action": batch["action"].tolist(),
    "action_is_pad": batch["action_is_pad"].tolist(),
    "canvas_range": [float(canvas.min()), float(canvas.max()), float(canvas.std())],
}))
sys.stdout.flush()
# then the lerobot-train command itself (its console-script entry point, same arguments)
sys.argv = ["lerobot-train", *args, f"--output_dir={out}/train"]
lerobot_train.main()
"""


def test_lerobot_train_loads_batches_and_trains_two_steps_with_default_backend(
    full_dataset: tuple[Path, IngestResult], tmp_path: Path
) -> None:
    root, _ = full_dataset
    folder = link_libs(tmp_path / "ffmpeg")
    env = dict(os.environ, HF_HUB_OFFLINE="1", HF_DATASETS_OFFLINE="1", WANDB_MODE="disabled")
    env["LD_LIBRARY_PATH"] = os.pathsep.join(p for p in (str(folder), env.get("LD_LIBRARY_PATH")) if p)
    run = subprocess.run(
        [sys.executable, "-c", _TRAIN, str(tmp_path / "outputs"), *ARGS, f"--dataset.root={root}"],
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    assert run.returncode == 0, (run.stdout + run.stderr)[-4000:]
    first, *log = run.stdout.splitlines()
    batch = json.loads(first)
    assert batch["backend"] == "torchcodec"  # LeRobot's default, not tacdata's pyav fallback
    ds = TacdataDataset.open(root)
    assert batch["delta_timestamps"] == {"action": [i / ds.fps for i in range(CHUNK)]}
    shapes = batch["shapes"]
    canvas = ds.features["observation.images.canvas"]["shape"]
    assert shapes["observation.images.canvas"] == [BATCH, canvas[2], canvas[0], canvas[1]]
    for key in ds.video_keys:  # every view feature arrives beside the canvas
        h, w, c = ds.features[key]["shape"]
        assert shapes[key] == [BATCH, c, h, w], key
    assert shapes["action"] == [BATCH, CHUNK, 8] and shapes["observation.state"] == [BATCH, 8]
    low, high, spread = batch["canvas_range"]
    assert 0.0 <= low < high <= 1.0 and spread > 0.01  # decoded frames, not a blank tensor
    # the action chunk is the dataset's own rows from the sampled frame on (padded past the episode)
    action = {}
    for path in ds.data_paths():
        rows = pq.read_table(path, columns=["index", "episode_index", "action"]).to_pydict()
        action |= {
            i: (e, a) for i, e, a in zip(rows["index"], rows["episode_index"], rows["action"], strict=True)
        }
    for index, chunk, pad in zip(batch["index"], batch["action"], batch["action_is_pad"], strict=True):
        episode = action[index][0]
        for k in range(CHUNK):
            if not pad[k]:
                assert action[index + k][0] == episode
                np.testing.assert_allclose(chunk[k], action[index + k][1], rtol=1e-6)
    text = "\n".join(log) + run.stderr  # lerobot-train logs to stderr
    assert "step:2 " in text and "End of training" in text, text[-3000:]
    assert "loss:nan" not in text
