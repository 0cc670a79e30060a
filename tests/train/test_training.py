"""A tiny TacPAC-shaped model trains Stage 1, then Stage 2, from DataLoader(num_workers=2) batches."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from torch.utils.data import DataLoader, Subset

from tacdata.train import (
    DatasetIndex,
    Stage1Dataset,
    Stage2Dataset,
    canvas_token_geometry,
    collate,
    split_episodes,
)

from .tiny_tacpac import TinyTacPAC

STEPS = 30


def _batches(dataset: torch.utils.data.Dataset, steps: int, seed: int):  # type: ignore[no-untyped-def]
    loader = DataLoader(
        dataset,
        batch_size=4,
        shuffle=True,
        num_workers=2,
        collate_fn=collate,
        persistent_workers=True,
        generator=torch.Generator().manual_seed(seed),
    )
    done = 0
    while done < steps:
        for batch in loader:
            yield batch
            done += 1
            if done == steps:
                return


def _falls(losses: list[float]) -> bool:
    first, last = np.mean(losses[:6]), np.mean(losses[-6:])
    return bool(last < 0.8 * first)


@pytest.fixture
def one_thread():  # type: ignore[no-untyped-def]
    """Train on one thread: the two loader workers need the other core (2-core CI)."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.mark.slow
@pytest.mark.usefixtures("one_thread")
def test_tiny_model_trains_stage1_then_stage2(train_dataset: Path) -> None:
    torch.manual_seed(0)
    index = DatasetIndex.open(train_dataset)
    split = split_episodes(list(index.episodes), val_fraction=0.0, seed=0)
    # the tiny model reads the canvas and, in Stage 2, tactile_now (8-bit or maps alike): raw mode
    # skips computing stress maps it does not need (tests/train/test_tactile.py checks those)
    stage1 = Stage1Dataset(train_dataset, index=index, episodes=split.train, progress=False, tactile="raw")
    picks = np.random.default_rng(0).choice(len(stage1), size=16, replace=False).tolist()
    model = TinyTacPAC(canvas_token_geometry(index.layout))  # type: ignore[arg-type]

    opt = torch.optim.Adam(model.base_parameters(), lr=3e-3)
    losses1 = []
    for batch in _batches(Subset(stage1, picks), STEPS, seed=1):
        loss = model.stage1_loss(batch)
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses1.append(loss.item())
    assert _falls(losses1), losses1

    for p in model.base_parameters():  # Stage 2 freezes the base model
        p.requires_grad_(False)
    frozen = [p.detach().clone() for p in model.base_parameters()]
    stage2 = Stage2Dataset(
        train_dataset,
        index=index,
        episodes=split.train,
        stats=stage1.stats,
        tactile_source="canvas",
        tactile="raw",
        seed=2,
    )
    trainable = [p for p in model.parameters() if p.requires_grad]
    opt = torch.optim.Adam(trainable, lr=3e-3)
    losses2 = []
    for batch in _batches(Subset(stage2, picks), STEPS, seed=3):
        plan, cache = model.plan(batch)
        loss = model.stage2_loss(batch, plan, cache)
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses2.append(loss.item())
    assert _falls(losses2), losses2
    assert all(torch.equal(a, b) for a, b in zip(frozen, model.base_parameters(), strict=True))
