"""The writer's one departure from LeRobot's path (tacdata.dataset.lerobot): no-op embed_images skipped."""

from __future__ import annotations

from types import SimpleNamespace

import datasets
import numpy as np

from tacdata.dataset.lerobot import _images_embedded_only_if_any


def _rows() -> datasets.Dataset:
    features = datasets.Features(
        {
            "observation.state": datasets.Sequence(length=3, feature=datasets.Value("float32")),
            "timestamp": datasets.Value("float32"),
            "index": datasets.Value("int64"),
        }
    )
    data = {
        "observation.state": np.arange(12, dtype=np.float32).reshape(4, 3),
        "timestamp": np.arange(4, dtype=np.float32) / 30,
        "index": np.arange(4),
    }
    return datasets.Dataset.from_dict(data, features=features)


def test_embed_images_is_identity_without_image_columns() -> None:
    from lerobot.datasets.utils import embed_images

    rows = _rows()
    assert embed_images(rows).with_format("arrow")[:].equals(rows.with_format("arrow")[:])


def test_skipped_only_without_image_features_and_restored() -> None:
    from lerobot.datasets import lerobot_dataset

    original = lerobot_dataset.embed_images
    rows = _rows()
    with _images_embedded_only_if_any(SimpleNamespace(hf_features=rows.features)):
        assert lerobot_dataset.embed_images is not original
        assert lerobot_dataset.embed_images(rows) is rows
    assert lerobot_dataset.embed_images is original
    images = datasets.Features({"observation.image": datasets.Image()})
    with _images_embedded_only_if_any(SimpleNamespace(hf_features=images)):
        assert lerobot_dataset.embed_images is original
    assert lerobot_dataset.embed_images is original
