"""Upstream TacPAC's per-prompt text-embedding cache: its path rule, prompt template and files.

Upstream's training scripts run with ``text_embedding_cache_dir`` set: one file per prompt,
written by ``scripts/vla/precompute_text_embeds.py`` and read by
``starVLA/utils/text_embedding_cache.py``. A task ``T`` becomes the prompt
``PROMPT_TEMPLATE.format(task=T, instruction=T)``; its file is
``<dir>/<sha256(prompt)>.t5_len<context_len>.<encoder_id>.pt``, a ``torch.save`` dict with
``context`` ``[L, D]`` and ``mask`` ``[L]``. The precompute script reads a dataset's prompts
from ``meta/tasks.jsonl`` (``{"task_index": i, "task": T}`` per line), which
``tacdata train prompts`` prints and ``tacdata export --to lerobot-v2.1`` writes.
"""

from __future__ import annotations

import hashlib
import json
from collections import OrderedDict
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from tacdata.errors import DatasetError

__all__ = [
    "DEFAULT_CONTEXT_LEN",
    "DEFAULT_ENCODER_ID",
    "PROMPT_TEMPLATE",
    "TextCache",
    "format_prompt",
    "tasks_jsonl",
    "text_cache_path",
]

#: Upstream's ``PROMPT_TEMPLATE`` (also ``framework.video_model.prompt_template`` in its config).
PROMPT_TEMPLATE = "A video recorded from a robot's point of view executing the following instruction: {task}"
DEFAULT_CONTEXT_LEN = 128
DEFAULT_ENCODER_ID = "wan22ti2v5b"
PRECOMPUTE_HINT = (
    "write it with upstream TacPAC's `python scripts/vla/precompute_text_embeds.py "
    "datasets.vla_data.text_embedding_cache_dir={cache}` over a dataset listing the task "
    "(`tacdata train prompts {dataset} --out DIR/meta/tasks.jsonl`, or `tacdata export {dataset} "
    "--to lerobot-v2.1`)"
)


def format_prompt(task: str, template: str | None = None) -> str:
    """The prompt of a task under upstream's template (``{task}`` and ``{instruction}`` both fill)."""
    return (template or PROMPT_TEMPLATE).format(task=str(task), instruction=str(task))


def text_cache_path(
    cache_dir: str | Path,
    prompt: str,
    context_len: int = DEFAULT_CONTEXT_LEN,
    encoder_id: str = DEFAULT_ENCODER_ID,
) -> Path:
    """Upstream's cache file of one (already formatted) prompt."""
    digest = hashlib.sha256(prompt.encode("utf-8")).hexdigest()
    return Path(cache_dir) / f"{digest}.t5_len{int(context_len)}.{encoder_id}.pt"


def tasks_jsonl(tasks: Mapping[int, str]) -> str:
    """``meta/tasks.jsonl`` text (LeRobot v2.1, what the precompute script reads)."""
    return "".join(
        json.dumps({"task_index": int(i), "task": str(t)}, ensure_ascii=False) + "\n"
        for i, t in sorted(tasks.items())
    )


class TextCache:
    """``context``/``context_mask`` of tasks from upstream's cache folder, loaded once per process.

    Args:
        cache_dir: Upstream's ``text_embedding_cache_dir``.
        prompt_template: Upstream's ``text_context_prompt_template`` (its default when ``None``).
        context_len: ``text_context_len`` (128).
        encoder_id: ``text_cache_encoder_id`` (``wan22ti2v5b``).
        dataset: Shown in the error hint.
        max_entries: Prompts kept in memory per process.
    """

    def __init__(
        self,
        cache_dir: str | Path,
        *,
        prompt_template: str | None = None,
        context_len: int = DEFAULT_CONTEXT_LEN,
        encoder_id: str = DEFAULT_ENCODER_ID,
        dataset: str | Path = "DATASET",
        max_entries: int = 64,
    ) -> None:
        self.cache_dir = Path(cache_dir)
        self.prompt_template = prompt_template
        self.context_len = int(context_len)
        self.encoder_id = encoder_id
        self.dataset = str(dataset)
        self.max_entries = max_entries
        self._loaded: OrderedDict[str, tuple[Any, Any]] = OrderedDict()

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_loaded"] = OrderedDict()
        return state

    def path(self, task: str) -> Path:
        return text_cache_path(
            self.cache_dir, format_prompt(task, self.prompt_template), self.context_len, self.encoder_id
        )

    def check(self, tasks: Iterable[str]) -> None:
        """Raise the missing-prompt error for the first task without a cache file."""
        for task in tasks:
            if not self.path(task).is_file():
                self._missing(task)

    def _missing(self, task: str) -> None:
        prompt = format_prompt(task, self.prompt_template)
        raise DatasetError(
            f"no text embedding for prompt {prompt!r} (task {task!r}) in the cache "
            f"(expected {self.path(task).name}); "
            + PRECOMPUTE_HINT.format(cache=self.cache_dir, dataset=self.dataset),
            file=self.cache_dir,
        )

    def load(self, task: str) -> tuple[Any, Any]:
        """``(context [L, D], context_mask [L] bool)`` of a task.

        Raises:
            DatasetError: The prompt has no cache file, or the file has the wrong length.
        """
        hit = self._loaded.get(task)
        if hit is not None:
            self._loaded.move_to_end(task)
            return hit
        import torch

        path = self.path(task)
        if not path.is_file():
            self._missing(task)
        try:
            payload = torch.load(path, map_location="cpu", weights_only=True)
            context, mask = payload["context"], payload["mask"].bool()
        except Exception as exc:  # a truncated or foreign file
            raise DatasetError(
                f"unreadable text cache file ({exc!r}); re-run the precompute", file=path
            ) from exc
        if context.shape[0] != self.context_len or mask.shape[0] != self.context_len:
            raise DatasetError(
                f"text cache holds {context.shape[0]} tokens, expected context_len={self.context_len}",
                file=path,
            )
        self._loaded[task] = (context, mask)
        while len(self._loaded) > self.max_entries:
            self._loaded.popitem(last=False)
        return context, mask
