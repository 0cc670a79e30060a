"""``tacdata train``: normalisation statistics, token geometry and sample checks for training."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from tacdata.cli.common import fail
from tacdata.errors import TacdataError

if TYPE_CHECKING:
    from tacdata.train.chunk import ChunkSpec

train_app = typer.Typer(
    help="Training adapters (TacPAC Stage 1 / Stage 2): statistics, token geometry, samples.",
    no_args_is_help=True,
)

Dataset = Annotated[Path, typer.Argument(help="A dataset made by `tacdata ingest`.")]
Frames = Annotated[int, typer.Option(help="Video frames per sample (1 + 4k).", min=2)]
Stride = Annotated[int, typer.Option(help="Control steps between sampled frames.", min=1)]
Horizon = Annotated[int | None, typer.Option(help="Action steps per chunk (default (latent_T-1)*4*stride).")]


def _spec(frames: int, stride: int, horizon: int | None) -> ChunkSpec:
    from tacdata.train import ChunkSpec

    latent = 1 + (frames - 1) // 4
    return ChunkSpec(frames=frames, frame_stride=stride, action_horizon=horizon or (latent - 1) * 4 * stride)


@train_app.command("stats")
def stats(
    dataset: Dataset,
    frames: Frames = 13,
    stride: Stride = 4,
    horizon: Horizon = None,
    cache_dir: Annotated[Path | None, typer.Option(help="Cache here instead of inside the dataset.")] = None,
) -> None:
    """Compute (once) and cache the normalisation statistics of relative action windows and state."""
    try:
        from tacdata.train import Stage1Dataset

        ds = Stage1Dataset(dataset, spec=_spec(frames, stride, horizon), cache_dir=cache_dir)
    except TacdataError as exc:
        fail(exc)
    where = Path(cache_dir) if cache_dir else dataset / "meta" / "tacdata_train"
    st = ds.stats
    typer.echo(f"statistics {st.key} (horizon {st.action_horizon}, relative dims {list(st.relative_dims)})")
    typer.echo(f"cached in {where / f'norm_stats-{st.key}.json'}")
    names = ds.index.names(ds.index.action_key) or [str(i) for i in range(len(st.action.min))]
    typer.echo(f"{'action dim':>12}  {'min':>10} {'max':>10} {'mean':>10} {'std':>10}")
    for i, name in enumerate(names):
        a = st.action
        typer.echo(f"{name:>12}  {a.min[i]:10.4f} {a.max[i]:10.4f} {a.mean[i]:10.4f} {a.std[i]:10.4f}")


@train_app.command("geometry")
def geometry(
    dataset: Dataset,
    frames: Frames = 13,
    patch: Annotated[int, typer.Option(help="Spatial DiT patch size (over latents).", min=1)] = 2,
) -> None:
    """Print the canvas token grid and where each tile's tokens sit (Wan2.2 VAE geometry)."""
    from tacdata.canvas import load_layout
    from tacdata.train import canvas_token_geometry

    try:
        geo = canvas_token_geometry(load_layout(dataset), patch=(1, patch, patch), frames=frames)
    except TacdataError as exc:
        fail(exc)
    typer.echo(
        f"{geo.latent_frames} latent frames x {geo.rows}x{geo.cols} tokens ({geo.token_px[0]}x"
        f"{geo.token_px[1]} px each) = {geo.num_tokens}; tactile columns from {geo.seam_col}"
    )
    for name, idx in geo.tile_tokens.items():
        per = len(idx) // geo.token_frames
        typer.echo(
            f"  {name}: {per} tokens per latent frame, first frame {idx[:per].min()}..{idx[:per].max()}"
        )
    typer.echo(f"visual {len(geo.visual_indices)} tokens, tactile {len(geo.tactile_indices)} tokens")


@train_app.command("sample")
def sample(
    dataset: Dataset,
    index: Annotated[int, typer.Option(help="Sample index.")] = 0,
    stage: Annotated[int, typer.Option(help="1 or 2.", min=1, max=2)] = 1,
    upstream: Annotated[bool, typer.Option(help="Show the upstream TacPAC dict instead.")] = False,
) -> None:
    """Build one training sample and print its keys, shapes and dtypes."""
    try:
        from tacdata.train import Stage1Dataset, Stage2Dataset, to_upstream

        ds = Stage2Dataset(dataset) if stage == 2 else Stage1Dataset(dataset)
        item = ds[index]
        if upstream:
            item = to_upstream(item)
    except (TacdataError, IndexError) as exc:
        fail(exc if isinstance(exc, TacdataError) else TacdataError(str(exc)))
    typer.echo(f"{len(ds)} samples; sample {index}:")
    for key, value in item.items():
        if hasattr(value, "shape"):
            typer.echo(f"  {key}: {tuple(value.shape)} {value.dtype}")
        elif isinstance(value, list) and value and hasattr(value[0], "shape"):
            typer.echo(f"  {key}: [{', '.join(str(tuple(v.shape)) for v in value)}] {value[0].dtype}")
        else:
            text = repr(value)
            typer.echo(f"  {key}: {text[:70] + '...' if len(text) > 70 else text}")


def register(app: typer.Typer) -> None:
    """Attach ``tacdata train`` to the main app."""
    app.add_typer(train_app, name="train")
