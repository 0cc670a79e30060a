"""Episode metadata as a Markdown document for the viewer's text panel."""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from typing import Any

import rerun as rr

from tacdata.view.episode import EPISODE_METADATA, EPISODE_TASK

__all__ = ["log_documents", "markdown_table"]


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    """A GitHub-style Markdown table."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def log_documents(
    rec: rr.RecordingStream,
    *,
    title: str,
    instruction: str,
    sections: Mapping[str, str],
    metadata: Mapping[str, Any] | None = None,
) -> None:
    """Log the task instruction and a metadata document (both static)."""
    rec.log(EPISODE_TASK, rr.TextDocument(instruction or "(no task instruction recorded)"), static=True)
    parts = [f"# {title}"]
    for heading, body in sections.items():
        parts += [f"## {heading}", body]
    if metadata:
        parts += ["## metadata", "```json\n" + json.dumps(metadata, indent=2, default=str) + "\n```"]
    rec.log(
        EPISODE_METADATA,
        rr.TextDocument("\n\n".join(parts), media_type=rr.MediaType.MARKDOWN),
        static=True,
    )
