"""``tacdata audit``: the Q2 diagnostic plus the tactile data audit, from one decode."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from tacdata.cli.common import EXIT_FAILED, AddressOption, ExecutorOption, fail
from tacdata.cli.phases import (
    DropOption,
    FiguresOption,
    GripperOption,
    GripperScaleOption,
    LagOption,
    MedianOption,
    MinHoldOption,
    OutOption,
    PerTaskOption,
    RateOption,
    SamplingOption,
    SchemaOption,
    SourcesArgument,
    SpeedOption,
    TactileOption,
    ThreadsOption,
    ToleranceOption,
    TravelOption,
    WindowOption,
    WorkersOption,
    analysis_kwargs,
    run_analysis,
    shared_options,
    summary_line,
)
from tacdata.errors import TacdataError


def audit(
    sources: SourcesArgument,
    out: OutOption,
    exclude_list: Annotated[
        Path | None,
        typer.Option(
            help="Also write the flagged episode indices here as a JSON list ([3, 7]), what "
            "lerobot-edit-dataset --operation.type delete_episodes --operation.episode_indices takes "
            "and tacdata.train skips (always written to OUT/exclude.json)."
        ),
    ] = None,
    delay_threshold: Annotated[
        float,
        typer.Option(
            help="Flag a tactile delay this far from the session median, or views this far apart "
            "(frames; default 3)."
        ),
    ] = 3.0,
    frozen_s: Annotated[
        float,
        typer.Option(help="Flag a view repeating identical frames for longer than this (s; default 1)."),
    ] = 1.0,
    drop_burst: Annotated[
        int, typer.Option(help="Flag a stream missing this many frames in one gap (default 3).", min=1)
    ] = 3,
    schema: SchemaOption = None,
    lag: LagOption = "1",
    per_task: PerTaskOption = None,
    sampling: SamplingOption = "stride",
    workers: WorkersOption = None,
    median_window: MedianOption = 5,
    speed: SpeedOption = 10.0,
    travel: TravelOption = 3.0,
    min_hold: MinHoldOption = 15,
    window: WindowOption = 8,
    drop_keyframes: DropOption = True,
    length_tolerance: ToleranceOption = 1.0,
    control_rate: RateOption = "auto",
    gripper: GripperOption = None,
    gripper_scale: GripperScaleOption = 1.0,
    tactile: TactileOption = [],  # noqa: B006
    figures: FiguresOption = True,
    decode_threads: ThreadsOption = False,
    executor: ExecutorOption = "local",
    address: AddressOption = None,
) -> None:
    """Audit tactile data: sensor delay behind the gripper, dead or frozen views, episodes
    without contact, stream timing and bitrate, beside the Q2 outputs of `tacdata phases`.

    Writes audit.json, audit.parquet (one row per episode), exclude.json and an Audit section
    of report.md into OUT, from the same single decode as the Q2 diagnostic. Exit 1 when any
    episode is flagged or failed. Example: tacdata audit raw/ --out audit --exclude-list bad.json
    """
    from tacdata.audit import AuditOptions, run_audit

    try:
        kwargs = analysis_kwargs(**shared_options(locals()))
        kwargs["audit"] = AuditOptions(
            delay_threshold_frames=delay_threshold, frozen_s=frozen_s, drop_burst_frames=drop_burst
        )
    except TacdataError as exc:
        fail(exc)
    kwargs["exclude_list"] = exclude_list
    result = run_analysis(run_audit, sources, out, kwargs, executor=executor, address=address, desc="audit")
    line, problems = summary_line(out)
    typer.echo(line)
    typer.echo(
        f"audit: {result['flagged']} of {result['episodes']} episodes flagged; "
        f"exclusion list in {exclude_list or out / 'exclude.json'}"
    )
    for item in result["flagged_episodes"][:20]:
        typer.echo(f"  {item['episode_index']}: {item['episode']}: {'; '.join(item['reasons'])}")
    if problems or result["flagged"]:
        raise typer.Exit(EXIT_FAILED)


def register(app: typer.Typer) -> None:
    """Attach ``tacdata audit`` to the main app."""
    app.command("audit")(audit)
