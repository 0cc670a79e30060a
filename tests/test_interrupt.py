"""SIGTERM unwinds like Ctrl-C, and a deferred block (a transaction's swap) always runs to its end."""

from __future__ import annotations

import os
import signal
import time
from collections.abc import Iterator

import pytest

from tacdata import interrupt


@pytest.fixture
def installed(monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    """tacdata's handlers in this process for one test, pytest's back afterwards."""
    saved = {sig: signal.getsignal(sig) for sig in interrupt.SIGNALS}
    monkeypatch.setattr(interrupt, "_received", None)
    interrupt.install()
    try:
        yield
    finally:
        for sig, handler in saved.items():
            signal.signal(sig, handler)


def _wait_for_signal() -> None:
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline:  # the handler runs between bytecodes of this loop
        time.sleep(0.01)
    raise AssertionError("the signal never arrived")


def test_sigterm_unwinds_and_is_remembered(installed: None) -> None:
    with pytest.raises(KeyboardInterrupt):
        os.kill(os.getpid(), signal.SIGTERM)
        _wait_for_signal()
    assert interrupt.received() == signal.SIGTERM


def test_a_signal_inside_a_deferred_block_stops_after_it(installed: None) -> None:
    finished = []
    with pytest.raises(KeyboardInterrupt), interrupt.deferred():
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.05)  # the handler has run by now, and did not raise
        finished.append(True)
    assert finished == [True]
    assert interrupt.received() == signal.SIGINT
