"""``tacdata synth``: record a synthetic tactile-rig session."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Annotated

import typer

from tacdata.cli.common import fail, progress_bar, tick
from tacdata.errors import TacdataError


def synth(
    out: Annotated[
        Path, typer.Argument(help="Session root to write (created if absent; episodes are appended).")
    ],
    task: Annotated[
        list[str],
        typer.Option(
            "--task", "-t", help="Task preset, repeatable: plug, fruit, chip, bottle, card, or 'all'."
        ),
    ] = ["plug"],  # noqa: B006
    episodes: Annotated[int, typer.Option(help="Episodes per task.", min=1)] = 4,
    seed: Annotated[int, typer.Option(help="Seed; the same seed writes the same session.")] = 0,
    rgb_size: Annotated[str, typer.Option(help="RGB camera size HxW.")] = "480x640",
    tactile_size: Annotated[str, typer.Option(help="Tactile sensor size HxW.")] = "480x640",
    fps: Annotated[int, typer.Option(help="Control and camera rate (Hz).")] = 30,
    tactile_gop: Annotated[int, typer.Option(help="HEVC keyframe interval of the tactile streams.")] = 120,
    scenecut: Annotated[
        bool, typer.Option(help="Let x265 add scene-cut keyframes to tactile streams.")
    ] = False,
    jitter_ms: Annotated[float, typer.Option(help="Camera timestamp jitter (std, ms).")] = 1.5,
    drop_rate: Annotated[float, typer.Option(help="Probability an RGB camera drops a frame.")] = 0.003,
    second_third_view: Annotated[
        bool, typer.Option(help="Record the optional second third-person camera.")
    ] = True,
    operators: Annotated[int, typer.Option(help="Spread episodes over this many operator folders.")] = 1,
    workers: Annotated[int, typer.Option(help="Episodes recorded in parallel.")] = 1,
    tactile_delay: Annotated[
        str | None,
        typer.Option(
            help="Delay the tactile content behind the gripper by N frames per episode, a comma list "
            "cycled over the recorded episodes, e.g. 0,3,6,10 (default: none; truth in ground_truth.json)."
        ),
    ] = None,
    delay_view: Annotated[
        list[str],
        typer.Option(
            help="Tactile view that --tactile-delay delays, repeatable (default: every tactile view)."
        ),
    ] = [],  # noqa: B006
    fault: Annotated[
        list[str],
        typer.Option(
            help="Break a tactile view: KIND:VIEW:EPISODE[:START_S[:DURATION_S]], KIND frozen (the frame "
            "repeats for DURATION_S, default 2) or dead (one constant image), EPISODE the recording "
            "index; repeatable."
        ),
    ] = [],  # noqa: B006
    export: Annotated[
        list[str],
        typer.Option(
            "--export",
            "-x",
            help="Also write the session as: "
            + ", ".join(EXPORT_FORMATS)
            + " (repeatable; into OUT-<format>/).",
        ),
    ] = [],  # noqa: B006
) -> None:
    """Record a synthetic Flexiv + InTac teleop session in the raw folder layout.

    Writes OUT/<date>/<operator>/episode_NNNN/ folders (videos, timestamps, CSVs,
    metadata.json) and OUT/ground_truth.json with the true holds, contact onsets and dropped
    frames. Example: tacdata synth raw --task plug --task fruit --episodes 4 --seed 0
    """
    from tacdata.synth import PRESETS, SynthConfig, record_session
    from tacdata.synth.faults import parse_fault

    unknown = [f for f in export if f not in EXPORT_FORMATS]
    if unknown:
        raise typer.BadParameter(
            f"unknown export format {unknown[0]!r}; choose from {', '.join(EXPORT_FORMATS)}"
        )

    tasks = tuple(PRESETS) if "all" in task else tuple(task)
    try:
        config = SynthConfig(
            tasks=tasks,
            episodes=episodes,
            seed=seed,
            fps=fps,
            rgb_size=_size(rgb_size),
            tactile_size=_size(tactile_size),
            tactile_gop=tactile_gop,
            tactile_scenecut=scenecut,
            jitter_ms=jitter_ms,
            drop_rate=drop_rate,
            second_third_view=second_third_view,
            operators=operators,
            tactile_delay_frames=_delays(tactile_delay),
            tactile_delay_views=tuple(delay_view),
            tactile_faults=tuple(parse_fault(f) for f in fault),
        )
        with progress_bar(total=len(tasks) * episodes, desc="synth", unit="ep") as bar:
            truths = record_session(out, config, workers=workers, progress=lambda _: tick(bar))
    except TacdataError as exc:
        fail(exc)
    for fmt in export:
        target = out.with_name(f"{out.name}-{fmt}")
        try:
            EXPORT_FORMATS[fmt](out, target)
        except TacdataError as exc:
            fail(exc)
        typer.echo(f"exported as {fmt} to {target}")
    frames = sum(t.frames for t in truths)
    typer.echo(f"wrote {len(truths)} episodes ({frames} frames) to {out}; truth: {out / 'ground_truth.json'}")


def _export_mcap(encoding: str) -> Callable[[Path, Path], object]:
    def run(session: Path, out: Path) -> object:
        from tacdata.synth.export_mcap import export_mcap

        return export_mcap(session, out, encoding=encoding)  # type: ignore[arg-type]

    return run


def _export_bag(ros_version: int, storage: str = "sqlite3") -> Callable[[Path, Path], object]:
    def run(session: Path, out: Path) -> object:
        from tacdata.synth.export_rosbag import export_rosbag

        return export_rosbag(session, out, ros_version=ros_version, storage=storage)  # type: ignore[arg-type]

    return run


#: ``--export`` formats: the same session re-written through tacdata's MCAP and bag exporters.
EXPORT_FORMATS: dict[str, Callable[[Path, Path], object]] = {
    "mcap-ros2": _export_mcap("ros2"),
    "mcap-protobuf": _export_mcap("protobuf"),
    "rosbag1": _export_bag(1),
    "rosbag2": _export_bag(2),
    "rosbag2-mcap": _export_bag(2, "mcap"),
}


def _delays(text: str | None) -> tuple[int, ...]:
    if not text:
        return ()
    try:
        return tuple(int(v) for v in text.split(","))
    except ValueError:
        raise typer.BadParameter(f"--tactile-delay expects frames such as 0,3,6,10, got {text!r}") from None


def _size(text: str) -> tuple[int, int]:
    try:
        h, w = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise typer.BadParameter(f"expected HxW such as 480x640, got {text!r}") from None
    if h < 16 or w < 16 or h % 2 or w % 2:
        raise typer.BadParameter(f"size {text!r}: both sides must be even and at least 16")
    return h, w
