"""Findings of a dataset check, and the report that collects them."""

from __future__ import annotations

import enum
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

__all__ = ["CheckReport", "Finding", "Level"]


class Level(enum.StrEnum):
    """How bad a finding is: errors fail the check, warnings do not."""

    ERROR = "error"
    WARNING = "warning"


@dataclass(frozen=True)
class Finding:
    """One problem found in a dataset, with where it is."""

    level: Level
    check: str
    message: str
    episode: int | None = None
    feature: str | None = None
    file: str | None = None

    def to_text(self) -> str:
        where = [
            f"episode {self.episode}" if self.episode is not None else "",
            self.feature or "",
            self.file or "",
        ]
        prefix = ", ".join(w for w in where if w)
        return f"{self.level.value:7s} [{self.check}] {prefix + ': ' if prefix else ''}{self.message}"


@dataclass
class CheckReport:
    """Everything ``tacdata check`` found, plus what it verified."""

    root: Path
    findings: list[Finding] = field(default_factory=list)
    checked: list[str] = field(default_factory=list)
    summary: dict[str, Any] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        """No error-level findings."""
        return not self.errors

    @property
    def convertible(self) -> bool:
        """The folder is an older LeRobot format (v2.x) that LeRobot's converter must bring to v3.0.

        Such a folder is no dataset tacdata reads: bad input, which the CLI exits 2 for, as every
        other command does on it. The report still lists what the conversion would miss.
        """
        return any(f.check == "version" for f in self.errors)

    @property
    def errors(self) -> list[Finding]:
        return [f for f in self.findings if f.level is Level.ERROR]

    @property
    def warnings(self) -> list[Finding]:
        return [f for f in self.findings if f.level is Level.WARNING]

    def error(self, check: str, message: str, **where: Any) -> None:
        """Record an error."""
        self.findings.append(Finding(Level.ERROR, check, message, **where))

    def warn(self, check: str, message: str, **where: Any) -> None:
        """Record a warning."""
        self.findings.append(Finding(Level.WARNING, check, message, **where))

    def to_dict(self) -> dict[str, Any]:
        return {
            "root": str(self.root),
            "ok": self.ok,
            "summary": self.summary,
            "checked": self.checked,
            "findings": [{**asdict(f), "level": f.level.value} for f in self.findings],
        }

    def to_text(self) -> str:
        """A readable report: summary, findings, verdict."""
        lines = [f"dataset {self.root}"]
        for k, v in self.summary.items():
            lines.append(f"  {k}: {v}")
        if self.checked:
            lines.append("  checked: " + ", ".join(self.checked))
        for f in self.findings:
            lines.append("  " + f.to_text())
        verdict = "OK" if self.ok else "FAILED"
        lines.append(f"{verdict}: {len(self.errors)} error(s), {len(self.warnings)} warning(s)")
        return "\n".join(lines)
