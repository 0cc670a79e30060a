"""Video features of a tacdata dataset: what each one shows and how it is stored.

One :class:`VideoFeature` serves both sides: ingest plans the features it writes with it, and
:class:`~tacdata.dataset.reader.TacdataDataset` returns it, shape filled in, for each video
feature of a dataset. Its :meth:`~VideoFeature.entry` is what tacdata keeps in the feature's
entry of ``meta/info.json`` (:data:`~tacdata.dataset.format.FEATURE_ENTRY`).
"""

from __future__ import annotations

import enum
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from tacdata.dataset.format import FORMAT_VERSION
from tacdata.errors import DatasetError
from tacdata.modes import TactileMode
from tacdata.video.encode import VideoSettings

__all__ = ["TactileMode", "VideoFeature", "VideoKind"]


class VideoKind(enum.StrEnum):
    """What a video feature shows."""

    CANVAS = "canvas"
    VISUAL = "visual"
    TACTILE = "tactile"


@dataclass(frozen=True)
class VideoFeature:
    """One video feature: key, kind, source view (or canvas), codec settings and shape.

    Attributes:
        key: Feature key (``observation.images.canvas``, ...).
        kind: What it shows.
        source: The schema view it shows (``canvas`` for the canvas).
        settings: Codec settings it was encoded with (``None``: not written by tacdata).
        mode: Re-encoded, or the source bitstream copied.
        shape: ``(height, width)`` in pixels, when known (always, for a stored feature).
    """

    key: str
    kind: VideoKind
    source: str
    settings: VideoSettings | None = None
    mode: TactileMode = TactileMode.ENCODE
    shape: tuple[int, int] | None = None

    @property
    def height(self) -> int:
        """Frame height in pixels (0 when not known yet)."""
        return self.shape[0] if self.shape else 0

    @property
    def width(self) -> int:
        """Frame width in pixels (0 when not known yet)."""
        return self.shape[1] if self.shape else 0

    @property
    def encoding(self) -> VideoSettings:
        """The codec settings to encode it with (ingest plans always have them).

        Raises:
            DatasetError: The feature has none (a dataset not written by tacdata).
        """
        if self.settings is None:
            raise DatasetError(f"video feature {self.key} has no codec settings", stream=self.key)
        return self.settings

    def describe(self) -> dict[str, Any]:
        """What the feature is and how it was encoded, JSON-ready.

        In copy mode the stored stream is the source bitstream (its own codec and keyframes);
        ``codec``, ``gop`` and ``crf`` then describe the re-encode used for episodes whose
        frames do not map 1:1, and ``stored`` says so.
        """
        entry: dict[str, Any] = {"kind": self.kind.value, "source": self.source, "mode": self.mode.value}
        if self.settings is not None:
            entry |= {
                "codec": self.settings.codec,
                "gop": self.settings.gop,
                "crf": self.settings.crf,
                "pix_fmt": self.settings.pix_fmt,
            }
        if self.mode is TactileMode.COPY:
            entry["stored"] = "source bitstream; codec/gop/crf only where an episode is re-encoded"
        return entry

    def entry(self) -> dict[str, Any]:
        """The :data:`~tacdata.dataset.format.FEATURE_ENTRY` of the feature in ``info.json``."""
        return {"format": FORMAT_VERSION, **self.describe()}

    @classmethod
    def from_entry(
        cls, key: str, entry: Mapping[str, Any] | None, *, shape: tuple[int, int] | None = None
    ) -> VideoFeature:
        """The feature from its stored description; guessed from the key when there is none.

        A LeRobot dataset not written by tacdata has no description: a key containing
        ``tactile`` is taken for a tactile view (upstream loaders use the same rule).
        """
        if not entry:
            kind = VideoKind.TACTILE if "tactile" in key else VideoKind.VISUAL
            return cls(key, kind, key.removeprefix("observation.images."), shape=shape)
        settings = None
        if entry.get("codec"):
            crf = entry.get("crf")
            settings = VideoSettings(
                codec=str(entry["codec"]),
                pix_fmt=str(entry.get("pix_fmt") or "yuv420p"),
                crf=int(crf) if crf is not None else None,
                gop=int(entry.get("gop") or 0),
            )
        return cls(
            key=key,
            kind=VideoKind(str(entry.get("kind") or VideoKind.VISUAL)),
            source=str(entry.get("source") or key.removeprefix("observation.images.")),
            settings=settings,
            mode=TactileMode(str(entry.get("mode") or TactileMode.ENCODE)),
            shape=shape,
        )
