"""The thread runner shortens the GIL switch interval while it runs, and always restores it.

A thread whose compiled case ends waits for the GIL while the other thread
runs Python; the interval bounds that wait (spacerobot.sweep.runners
GIL_SWITCH_INTERVAL_S).  The process-wide setting must come back to the
caller's value however the run ends.
"""
import sys
from types import SimpleNamespace

import pytest

from spacerobot.sweep import runners


def chunks(n):
    return [[SimpleNamespace(case=i)] for i in range(n)]


def test_the_interval_is_short_during_the_run_and_restored_after(monkeypatch):
    seen = []
    monkeypatch.setattr(runners, "run_chunk", lambda cases, keep, stop: seen.append(sys.getswitchinterval()) or [])
    before = sys.getswitchinterval()
    assert before > runners.GIL_SWITCH_INTERVAL_S
    done = []
    runners.ThreadRunner(2).run(chunks(6), frozenset(), done.append)
    assert seen == pytest.approx([runners.GIL_SWITCH_INTERVAL_S] * 6) and len(done) == 6
    assert sys.getswitchinterval() == before


def test_the_interval_is_restored_when_a_chunk_raises(monkeypatch):
    def boom(cases, keep, stop):
        raise ValueError("chunk failed")

    monkeypatch.setattr(runners, "run_chunk", boom)
    before = sys.getswitchinterval()
    with pytest.raises(ValueError, match="chunk failed"):
        runners.ThreadRunner(2).run(chunks(4), frozenset(), lambda r: None)
    assert sys.getswitchinterval() == before


def test_a_caller_shorter_interval_is_kept(monkeypatch):
    monkeypatch.setattr(runners, "run_chunk", lambda cases, keep, stop: [])
    before = sys.getswitchinterval()
    try:
        sys.setswitchinterval(1e-5)
        runners.ThreadRunner(2).run(chunks(2), frozenset(), lambda r: None)
        assert sys.getswitchinterval() == pytest.approx(1e-5)
    finally:
        sys.setswitchinterval(before)
