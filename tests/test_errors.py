"""Errors pickle whole, and context is added in one way that leaves the original as it was."""

from __future__ import annotations

import pickle

import pytest

from tacdata import errors
from tacdata.errors import DecodeError, ErrorContext, SourceError, TacdataError

CLASSES = [
    c for c in vars(errors).values() if isinstance(c, type) and issubclass(c, TacdataError)
]


@pytest.mark.parametrize("cls", CLASSES, ids=lambda c: c.__name__)
def test_every_error_pickles_with_its_type_message_and_context(cls: type[TacdataError]) -> None:
    error = cls("it broke; fix it", episode="2024/op/episode_0001", file="a/b.mp4", stream="cam", time_s=1.5)
    back = pickle.loads(pickle.dumps(error))
    assert type(back) is cls
    assert back.message == "it broke; fix it"
    assert back.where == ErrorContext("2024/op/episode_0001", "a/b.mp4", "cam", 1.5)
    assert str(back) == str(error) == (
        "episode 2024/op/episode_0001, stream cam, file a/b.mp4, t=1.500s: it broke; fix it"
    )
    assert back.as_dict() == error.as_dict() and back.as_dict()["error"] == cls.__name__


def test_with_context_fills_what_is_missing_and_leaves_the_original() -> None:
    try:
        try:
            raise KeyError("frame 7")
        except KeyError as cause:
            raise DecodeError("corrupt packet", stream="left_tactile") from cause
    except DecodeError as exc:
        original = exc
    richer = original.with_context(episode="ep 1", stream="another", file="x.mp4")
    assert type(richer) is DecodeError and isinstance(richer, SourceError)
    # the raiser's stream wins over the one added later
    assert str(richer) == "episode ep 1, stream left_tactile, file x.mp4: corrupt packet"
    assert original.where == ErrorContext(stream="left_tactile")  # untouched
    assert isinstance(richer.__cause__, KeyError) and richer.__traceback__ is original.__traceback__
    with pytest.raises(AttributeError):
        original.episode = "edited in place"  # type: ignore[misc]  # context is read-only
    assert pickle.loads(pickle.dumps(richer)).where == richer.where


class _WithExtraError(SourceError):
    """A subclass whose constructor takes other arguments still pickles."""

    def __init__(self, path: str, count: int) -> None:
        super().__init__(f"{count} bad frames", file=path)
        self.count = count


def test_subclass_with_its_own_arguments_round_trips() -> None:
    back = pickle.loads(pickle.dumps(_WithExtraError("v.mp4", 3).with_context(episode="e")))
    assert (type(back), back.count, str(back)) == (_WithExtraError, 3, "episode e, file v.mp4: 3 bad frames")
