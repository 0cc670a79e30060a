"""One two-node Ray cluster on loopback for the Ray tests, and dataset comparison."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.parquet as pq
import pytest

from tacdata.dataset import TacdataDataset
from tacdata.executor.ray_cluster import local_cluster_env

local_cluster_env()  # before ray is imported: bind 127.0.0.1 only

#: Object store per node: tasks return small results, videos stay on disk.
STORE_BYTES = 80 * 1024**2


@pytest.fixture(scope="module")
def ray_cluster() -> Iterator[Any]:
    """A head node and one worker node, 1 CPU each, all on 127.0.0.1; torn down after the module."""
    local_cluster_env()  # also when something imported ray before this module
    import ray
    from ray.cluster_utils import Cluster

    cluster = None
    try:
        # Ray waits a fixed 30 s for a raylet to register; on a loaded 2-core machine that can
        # run out, so a failed start is torn down and tried again before the tests give up.
        for attempt in range(3):
            try:
                cluster = Cluster(
                    initialize_head=True,
                    head_node_args={
                        "num_cpus": 1,
                        "include_dashboard": False,
                        "object_store_memory": STORE_BYTES,
                    },
                )
                cluster.add_node(num_cpus=1, object_store_memory=STORE_BYTES)
                ray.init(address=cluster.address, logging_level="WARNING")
                cluster.wait_for_nodes()
                break
            except Exception:
                ray.shutdown()
                if cluster is not None:
                    cluster.shutdown()
                    cluster = None
                if attempt == 2:
                    raise
        yield cluster
    finally:
        ray.shutdown()
        if cluster is not None:
            cluster.shutdown()  # kills every raylet, worker and GCS process it started


def _rows(root: Path) -> dict[str, np.ndarray]:
    import pandas as pd

    tables = [pq.read_table(p).to_pandas() for p in sorted((root / "data").glob("*/*.parquet"))]
    df = pd.concat(tables).sort_values("index")
    return {c: np.stack(df[c].to_numpy()) for c in df.columns}


def _episodes_meta(root: Path) -> list[dict[str, Any]]:
    dataset = TacdataDataset.open(root)
    out = []
    for ep in dataset.episodes:
        prov = dataset.provenance(ep)
        out.append({"episode_index": ep.index, "length": ep.length, **(prov.to_dict() if prov else {})})
    return out


def assert_same_dataset(ours: Path, theirs: Path, *, layout: bool = True) -> None:
    """Same frames, numeric data and metadata; run timings may differ.

    ``layout``: also the same file layout and video bytes (off for a resumed dataset, whose
    frames are compared decoded).
    """
    a, b = _rows(ours), _rows(theirs)
    assert a.keys() == b.keys()
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    info = [json.loads((r / "meta" / "info.json").read_text()) for r in (ours, theirs)]
    assert info[0] == info[1]
    # an episode appended to a committed dataset folds into the stats in another order (float32 rounding)
    stats = [json.loads((r / "meta" / "stats.json").read_text()) for r in (ours, theirs)]
    assert stats[0].keys() == stats[1].keys()
    for key, by_stat in stats[0].items():
        assert by_stat.keys() == stats[1][key].keys(), key
        for stat, value in by_stat.items():
            np.testing.assert_allclose(value, stats[1][key][stat], rtol=1e-6, err_msg=f"{key} {stat}")
    assert _episodes_meta(ours) == _episodes_meta(theirs)
    assert pq.read_table(ours / "meta" / "tasks.parquet").equals(
        pq.read_table(theirs / "meta" / "tasks.parquet")
    )
    eps = [_episode_table(r) for r in (ours, theirs)]
    if not layout:  # a resumed run starts new data/video files at each commit
        eps = [{k: v for k, v in e.items() if not k.endswith(_LAYOUT)} for e in eps]
    assert eps[0] == eps[1]
    if layout:
        videos = sorted(p.relative_to(ours) for p in (ours / "videos").rglob("*.mp4"))
        assert videos == sorted(p.relative_to(theirs) for p in (theirs / "videos").rglob("*.mp4"))
        for rel in videos:
            assert (ours / rel).read_bytes() == (theirs / rel).read_bytes(), rel
        return
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds, ref = (LeRobotDataset("t/t", root=r, video_backend="pyav") for r in (ours, theirs))
    assert len(ds) == len(ref)
    keys = list(ds.meta.video_keys)
    for i in range(0, len(ds), max(1, len(ds) // 7)):
        for key in keys:
            assert (ds[i][key] == ref[i][key]).all().item(), (i, key)


_LAYOUT = ("chunk_index", "file_index", "from_timestamp", "to_timestamp")


def _episode_table(root: Path) -> dict[str, list[Any]]:
    import pyarrow as pa

    table = pa.concat_tables(
        pq.read_table(p) for p in sorted((root / "meta" / "episodes").glob("*/*.parquet"))
    )
    return table.sort_by("episode_index").to_pydict()
