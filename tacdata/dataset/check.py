"""``tacdata check``: verify a LeRobot dataset, reporting each defect instead of crashing.

Checks, in order: metadata readable and format v3.0; episode/frame counts agree across
``info.json``, the episode table and the data files; frame indices and timestamps regular;
every episode's decoded frame count per video feature equals its row count; stats present;
the canvas layout (stored in the canvas feature's entry of ``info.json``) present and
consistent with the canvas feature, and per-episode provenance kept;
and finally that ``LeRobotDataset`` itself loads it and decodes each episode's first and
last frame.
"""

from __future__ import annotations

import json
from collections import defaultdict
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from tacdata.canvas import CanvasLayout
from tacdata.dataset.features import VideoKind
from tacdata.dataset.format import (
    BOOKKEEPING_FEATURES,
    EPISODES_DIR,
    INFO_FILE,
    PHASE_FEATURES,
    STATS_FILE,
    TASKS_FILE,
    V30,
    convert_command,
)
from tacdata.dataset.meta import DatasetMeta
from tacdata.dataset.reader import TacdataDataset
from tacdata.dataset.report import CheckReport
from tacdata.errors import DatasetError, DecodeError, TacdataError
from tacdata.video.index import VideoIndex
from tacdata.video.segment import VideoSegment

__all__ = ["check_dataset"]

_TS_TOL = 1e-4  # LeRobot's default tolerance_s


def check_dataset(
    root: Path, *, repo_id: str = "tacdata/check", decode: bool = True, load: bool = True
) -> CheckReport:
    """Check the dataset at ``root`` and return the findings (never raises on a bad dataset).

    Args:
        root: Dataset folder.
        repo_id: Repo id passed to LeRobot (only used as a label offline).
        decode: Decode every video to count frames (else count packets, faster).
        load: Also open it with ``LeRobotDataset`` and decode episode boundaries.
    """
    report = CheckReport(root=Path(root))
    if not _check_meta_files(Path(root), report):
        return report
    try:
        dataset = TacdataDataset.open(Path(root), any_version=True)
    except TacdataError as exc:
        report.error("meta", exc.message, file=exc.file)
        return report
    meta = dataset.meta
    report.checked.append("meta")
    report.summary.update(
        {
            "format": meta.version,
            "episodes (info.json)": meta.info.get("total_episodes"),
            "episodes (metadata)": len(meta.episodes),
            "frames (info.json)": meta.info.get("total_frames"),
            "fps": meta.info.get("fps"),
            "video features": ", ".join(meta.video_keys) or "none",
        }
    )
    if meta.version != V30:
        report.error(
            "version",
            f"this is LeRobot {meta.version}; lerobot 0.4.4 reads only v3.0: convert it with LeRobot's "
            f"converter ({convert_command(meta.root)})",
            file=INFO_FILE,
        )
        _check_counts(meta, report)
        _check_v2_files(meta, report)
        return report
    _check_counts(meta, report)
    rows = _check_data(meta, report)
    _check_videos(dataset, report, rows, decode=decode)
    _check_stats(meta, report)
    _check_values(meta, report)
    _check_canvas(dataset, report)
    if load:
        _check_load(meta, report, repo_id)
    return report


def _check_meta_files(root: Path, report: CheckReport) -> bool:
    """Every metadata file of a v3.0 dataset present and readable, before anything loads them.

    LeRobot reports a missing ``tasks.parquet`` as a failed Hub download, and a corrupt one as
    an Arrow error; both are named here with the file instead.
    """
    import pyarrow.parquet as pq

    info = root / INFO_FILE
    if not info.is_file():
        return True  # the owner says what this folder is instead
    try:
        version = json.loads(info.read_text(encoding="utf-8")).get("codebase_version")
    except (OSError, ValueError, AttributeError) as exc:
        report.error("meta", f"{INFO_FILE} is not a JSON object ({exc})", file=INFO_FILE)
        return False
    if version != V30:
        return True  # older layouts have other files; the version step explains
    ok = True
    episodes = sorted((root / EPISODES_DIR).glob("*/*.parquet"))
    if not episodes:
        report.error("meta", f"no episode metadata under {EPISODES_DIR}", file=EPISODES_DIR)
        ok = False
    for path in [root / TASKS_FILE, *episodes]:
        rel = path.relative_to(root).as_posix()
        if not path.is_file():
            report.error("meta", f"{rel} is missing (the dataset cannot load without it)", file=rel)
            ok = False
            continue
        try:
            pq.read_metadata(path)
        except Exception as exc:  # Arrow raises several types on a corrupt file
            report.error("meta", f"{rel} is not a readable parquet file ({_short(exc)})", file=rel)
            ok = False
    stats = root / STATS_FILE
    if stats.is_file():
        try:
            json.loads(stats.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            report.error("meta", f"{STATS_FILE} is not valid JSON ({exc})", file=STATS_FILE)
            ok = False
    return ok


def _check_counts(meta: DatasetMeta, report: CheckReport) -> None:
    report.checked.append("counts")
    info, eps = meta.info, meta.episodes
    total = info.get("total_episodes")
    if total != len(eps):
        report.error(
            "counts",
            f"info.json claims total_episodes={total} but the episode metadata holds {len(eps)}",
            file="meta/info.json",
        )
    lengths = sum(int(e.get("length") or 0) for e in eps)
    if info.get("total_frames") != lengths:
        report.error(
            "counts",
            f"info.json claims total_frames={info.get('total_frames')} but the episodes' lengths "
            f"sum to {lengths}",
            file="meta/info.json",
        )
    split = (info.get("splits") or {}).get("train")
    if split is not None and split != f"0:{len(eps)}":
        report.error(
            "counts", f"splits.train is {split!r} but there are {len(eps)} episodes", file="meta/info.json"
        )
    indices = [e.get("episode_index") for e in eps]
    if indices != list(range(len(eps))):
        report.error("counts", f"episode indices are not 0..{len(eps) - 1} in order: {indices[:10]}...")
    if meta.version == "v3.0":
        pos = 0
        for e in eps:
            if e.get("dataset_from_index") != pos:
                report.error(
                    "counts",
                    f"dataset_from_index is {e.get('dataset_from_index')}, expected {pos}",
                    episode=e.get("episode_index"),
                )
            pos = int(e.get("dataset_to_index") or pos)


def _check_v2_files(meta: DatasetMeta, report: CheckReport) -> None:
    report.checked.append("files")
    chunks = int(meta.info.get("chunks_size") or 1000)
    data_path = meta.info.get("data_path") or ""
    video_path = meta.info.get("video_path") or ""
    missing_data = []
    missing_video: dict[str, list[int]] = defaultdict(list)
    for e in meta.episodes:
        i = int(e["episode_index"])
        fmt = {"episode_chunk": i // chunks, "episode_index": i}
        if data_path and not (meta.root / data_path.format(**fmt)).is_file():
            missing_data.append(i)
        for key in meta.video_keys:
            if video_path and not (meta.root / video_path.format(video_key=key, **fmt)).is_file():
                missing_video[key].append(i)
    present = len(meta.episodes) - len(missing_data)
    if missing_data:
        report.error(
            "files",
            f"data files missing for {len(missing_data)} of {len(meta.episodes)} listed episodes "
            f"(present: {present}; first missing: episode {missing_data[0]})",
        )
    for key, eps in missing_video.items():
        report.error(
            "files", f"video files missing for {len(eps)} listed episodes (first: {eps[0]})", feature=key
        )


def _check_data(meta: DatasetMeta, report: CheckReport) -> dict[int, int]:
    """Rows per episode in the data files; checks frame indices and timestamps."""
    import pyarrow.parquet as pq

    report.checked.append("data")
    rows: dict[int, int] = defaultdict(int)
    paths = sorted((meta.root / "data").glob("*/*.parquet"))
    if not paths:
        report.error("data", "no data parquet files under data/")
        return rows
    fps = meta.fps or 1.0
    expected_index = 0
    columns = [k for k, ft in meta.features.items() if isinstance(ft, dict) and ft.get("dtype") != "video"]
    for path in paths:
        rel = str(path.relative_to(meta.root))
        try:
            names = set(pq.read_schema(path).names)
            table = pq.read_table(path, columns=["episode_index", "frame_index", "timestamp", "index"])
        except Exception as exc:  # a writer that was never finalised leaves no footer
            report.error("data", f"unreadable parquet ({exc}); was the writer finalised?", file=rel)
            continue
        missing = [k for k in columns if k not in names]
        if missing:  # LeRobot loads such a file and its samples silently lack the feature
            text = f"columns of features in meta/info.json missing: {', '.join(missing)}"
            report.error("data", text, file=rel)
        ep = table.column("episode_index").to_numpy()
        fi = table.column("frame_index").to_numpy()
        ts = table.column("timestamp").to_numpy().astype(np.float64)
        idx = table.column("index").to_numpy()
        if len(idx) and (idx[0] != expected_index or np.any(np.diff(idx) != 1)):
            report.error("data", f"global index is not contiguous from {expected_index}", file=rel)
        expected_index = int(idx[-1]) + 1 if len(idx) else expected_index
        for e in np.unique(ep):
            sel = ep == e
            n = int(sel.sum())
            rows[int(e)] += n
            if not np.array_equal(fi[sel], np.arange(n)):
                report.error("timestamps", "frame_index is not 0..length-1", episode=int(e), file=rel)
            bad = np.flatnonzero(~(np.abs(ts[sel] - fi[sel] / fps) <= _TS_TOL))  # NaN is off too
            if len(bad):
                report.error(
                    "timestamps",
                    f"timestamp is not frame_index/fps at {len(bad)} rows "
                    f"(first: frame {int(fi[sel][bad[0]])})",
                    episode=int(e),
                    file=rel,
                )
    for e in meta.episodes:
        i = int(e["episode_index"])
        if rows.get(i, 0) != int(e.get("length") or 0):
            report.error(
                "data", f"{rows.get(i, 0)} rows in data files but length {e.get('length')}", episode=i
            )
    extra = sorted(set(rows) - {int(e["episode_index"]) for e in meta.episodes})
    if extra:
        report.error("data", f"data files hold rows of episodes missing from the metadata: {extra[:10]}")
    report.checked.append("timestamps")
    return rows


def _check_videos(
    dataset: TacdataDataset, report: CheckReport, rows: dict[int, int], *, decode: bool
) -> None:
    report.checked.append("videos")
    meta = dataset.meta
    try:
        episodes = dataset.episodes
    except DatasetError:
        return  # reported by the counts check
    for key in meta.video_keys:
        by_file: dict[str, list[tuple[Mapping[str, Any], VideoSegment]]] = defaultdict(list)
        for ep in episodes:
            e = ep.row
            try:
                segment = dataset.segment(ep, key)
            except DatasetError:
                report.error(
                    "videos", "episode has no video file reference", episode=e["episode_index"], feature=key
                )
                continue
            by_file[segment.path.relative_to(meta.root).as_posix()].append((e, segment))
        shape = tuple(meta.features[key].get("shape") or ())
        for rel, eps in sorted(by_file.items()):
            path = meta.root / rel
            if not path.is_file():
                report.error(
                    "videos",
                    f"video file missing; {len(eps)} episode(s) reference it "
                    f"(episodes {eps[0][0]['episode_index']}..{eps[-1][0]['episode_index']})",
                    feature=key,
                    file=rel,
                )
                continue
            try:
                index = _index(path, decode=decode)
            except DecodeError as exc:
                held = [int(e["episode_index"]) for e, _ in eps]
                which = f"episode {held[0]}" if len(held) == 1 else f"episodes {', '.join(map(str, held))}"
                report.error("videos", f"{exc.message} (the file holds {which})", feature=key, file=rel)
                continue
            size = (index.height, index.width)
            if shape and size not in (shape[:2], shape[1:]):
                report.error(
                    "videos",
                    f"decoded size {size} does not match the feature shape {shape}",
                    feature=key,
                    file=rel,
                )
            for e, segment in eps:
                got = index.count_within(*segment.window)
                want = int(e.get("length") or 0)
                if got != want:
                    report.error(
                        "videos",
                        f"{got} decoded frames in [{segment.start_s:.3f}, {segment.stop_s:.3f}) s but "
                        f"{want} rows",
                        episode=e["episode_index"],
                        feature=key,
                        file=rel,
                    )


def _index(path: Path, *, decode: bool) -> VideoIndex:
    """The whole file's index; with ``decode`` its frame times are those the decoder produces."""
    if decode:
        from tacdata.video.ffmpeg_log import ffmpeg_quiet

        ffmpeg_quiet()  # PyAV's Python log callback can deadlock threaded decoders
    return VideoIndex.read(path, decode=decode)


def _check_stats(meta: DatasetMeta, report: CheckReport) -> None:
    report.checked.append("stats")
    if meta.stats is None:
        report.error("stats", "meta/stats.json is missing (needed for normalisation)")
        return
    for key, ft in meta.features.items():
        if not isinstance(ft, dict) or ft.get("dtype") in ("string",):
            continue
        st = meta.stats.get(key)
        if not isinstance(st, dict):
            report.error("stats", "no statistics for this feature", feature=key)
            continue
        missing = [s for s in ("min", "max", "mean", "std", "count") if s not in st]
        if missing:
            report.error("stats", f"statistics lack {', '.join(missing)}", feature=key)
            continue
        if any(
            not np.all(np.isfinite(np.asarray(st[s], dtype=float))) for s in ("min", "max", "mean", "std")
        ):
            report.error("stats", "statistics contain NaN or infinite values", feature=key)


#: Recomputed statistics must match ``stats.json`` this closely: min and max exactly, the mean
#: within this relative tolerance, the variance within it relative to ``max(var, mean**2)``
#: (LeRobot aggregates per-episode stats as ``E[x**2] - E[x]**2``, whose rounding leaves a
#: constant column a std of a few 1e-6 instead of 0).
STATS_RTOL = 1e-4
_STATS_ATOL = 1e-9


def _check_values(meta: DatasetMeta, report: CheckReport) -> None:
    """Every numeric column scanned for NaN/inf, and its statistics recomputed from the rows."""
    import pyarrow.parquet as pq

    report.checked.append("values")
    keys = [
        k
        for k, ft in meta.features.items()
        if isinstance(ft, dict)
        and ft.get("dtype") in ("float32", "float64", "int64", "int32", "bool")
        and k not in BOOKKEEPING_FEATURES
    ]
    parts: dict[str, list[np.ndarray]] = {k: [] for k in keys}
    for path in sorted((meta.root / "data").glob("*/*.parquet")):
        try:
            table = pq.read_table(path, columns=list(keys))
        except Exception:  # an unreadable file or a missing column: reported by the data step
            return
        for key in keys:
            column = table.column(key).combine_chunks()
            values = column.flatten() if hasattr(column, "flatten") else column
            parts[key].append(
                np.asarray(values.to_numpy(zero_copy_only=False), dtype=np.float64).reshape(len(column), -1)
            )
    for key in keys:
        if not parts[key]:
            continue
        data = np.concatenate(parts[key])
        width = int(np.prod(meta.features[key].get("shape") or [1]))
        if data.shape[1] != width:
            text = f"rows hold {data.shape[1]} values but meta/info.json's shape says {width}"
            report.error("values", text, feature=key)
            continue
        bad = ~np.isfinite(data)
        if bad.any():
            rows = np.flatnonzero(bad.any(axis=1))
            report.error(
                "values",
                f"{int(bad.sum())} NaN or infinite values (first at global row {int(rows[0])})",
                feature=key,
            )
            continue
        if key in PHASE_FEATURES:  # a write-back's; episodes appended later are not in its stats
            continue
        _compare_stats(key, data, (meta.stats or {}).get(key), report)


def _compare_stats(key: str, data: np.ndarray, stored: object, report: CheckReport) -> None:
    if not isinstance(stored, dict) or not len(data):
        return
    want = {
        "min": data.min(axis=0),
        "max": data.max(axis=0),
        "mean": data.mean(axis=0),
        "std": data.std(axis=0),
    }
    for name, value in want.items():
        try:
            have = np.asarray(stored[name], dtype=np.float64).reshape(value.shape)
        except (KeyError, TypeError, ValueError):
            continue  # missing or misshapen: reported by the stats step
        exact = name in ("min", "max")
        if exact:
            close = np.array_equal(have, value)
        elif name == "mean":
            close = np.allclose(have, value, rtol=STATS_RTOL, atol=_STATS_ATOL)
        else:
            scale = np.maximum(value**2, want["mean"] ** 2)
            close = bool(np.all(np.abs(have**2 - value**2) <= STATS_RTOL * scale + _STATS_ATOL))
        if not close:
            worst = int(np.argmax(np.abs(have - value)))
            report.error(
                "stats",
                f"{name} in stats.json does not match the data (dimension {worst}: stored "
                f"{have.ravel()[worst]:.6g}, recomputed {value.ravel()[worst]:.6g}"
                + ("" if exact else f", tolerance rtol {STATS_RTOL:g}")
                + ")",
                feature=key,
            )


def _check_tiles(layout: CanvasLayout, key: str, report: CheckReport) -> None:
    """Every tile inside the canvas and none overlapping another."""
    for tile in layout.tiles:
        if not tile.fits(layout.width, layout.height):
            report.error(
                "canvas",
                f"tile {tile.name} ({tile.w}x{tile.h} at x={tile.x}, y={tile.y}) does not fit the "
                f"{layout.height}x{layout.width} canvas",
                feature=key,
            )
    tiles = list(layout.tiles)
    for i, a in enumerate(tiles):
        for b in tiles[i + 1 :]:
            if a.overlaps(b):
                report.error("canvas", f"tiles {a.name} and {b.name} overlap", feature=key)


def _check_canvas(dataset: TacdataDataset, report: CheckReport) -> None:
    report.checked.append("canvas")
    if not dataset.is_tacdata:
        report.warn(
            "canvas", "no tacdata canvas layout in meta/info.json: not written by tacdata, nothing to check"
        )
        return
    for name, video in dataset.videos.items():
        if video.kind is VideoKind.TACTILE and "tactile" not in name:
            report.error(
                "canvas", "tactile view feature name lacks 'tactile' (upstream loaders need it)", feature=name
            )
    _check_provenance(dataset, report)
    key = dataset.canvas_key
    if key is None:  # a rig without a canvas (its schema has none)
        views = len(dataset.videos)
        report.summary["canvas"] = f"none ({views} view features)" if views else "none (numeric only)"
        return
    try:
        layout = dataset.require_layout()
    except TacdataError as exc:
        report.error("canvas", f"canvas layout missing or invalid ({exc.message})", file=INFO_FILE)
        return
    shape = tuple(dataset.features[key].get("shape") or ())
    if shape[:2] != (layout.height, layout.width):
        report.error(
            "canvas",
            f"feature shape {shape} does not match the {layout.height}x{layout.width} layout",
            feature=key,
        )
    _check_tiles(layout, key, report)
    report.summary["canvas"] = (
        f"{layout.height}x{layout.width}, {len(layout.tiles)} tiles, seam x={layout.seam_x}"
    )


def _check_provenance(dataset: TacdataDataset, report: CheckReport) -> None:
    try:
        loss = dataset.provenance_loss()
    except DatasetError:
        return  # no episodes: reported by the counts check
    if loss is not None:
        report.warn("provenance", loss.message())


def _check_load(meta: DatasetMeta, report: CheckReport, repo_id: str) -> None:
    report.checked.append("load")
    try:
        from tacdata.dataset import lerobot

        ds = lerobot.load_dataset(meta.root, repo_id=repo_id, video_backend="pyav")
    except Exception as exc:  # LeRobot raises many unrelated types
        why = f"{type(exc).__name__}: {_short(exc)}"
        if type(exc).__name__ == "OfflineModeIsEnabled":
            why = "files are missing locally, so it tried to download them from the Hub (offline)"
        report.error("load", f"LeRobotDataset cannot load it ({why})")
        return
    if len(ds) != sum(int(e.get("length") or 0) for e in meta.episodes):
        report.error(
            "load", f"LeRobotDataset sees {len(ds)} frames, the episode table {meta.info.get('total_frames')}"
        )
    for e in meta.episodes:
        lo, hi = int(e["dataset_from_index"]), int(e["dataset_to_index"])
        for i in {lo, hi - 1}:
            if not 0 <= i < len(ds):
                continue
            try:
                ds[i]
            except Exception as exc:  # decoding failures surface as assorted types
                report.error(
                    "load",
                    f"frame {i - lo} does not load ({type(exc).__name__}: {_short(exc)})",
                    episode=e["episode_index"],
                )
                break


def _short(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return (text[0] if text else "")[:300]
