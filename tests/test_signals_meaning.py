"""warpfly.signals.deferred against what it promises beyond a single signal: a block that no signal interrupts
returns as it would without it, a signal whose earlier handler ignored it stays ignored, and of two signals the
first is raised as its own handler would raise it. In this process, with SIGTERM and SIGHUP only (the suite's
SIGINT state is not to be relied on: tests/test_signals_deferred.py)."""

import os
import signal

import pytest

from warpfly import signals


class Came(Exception):
    pass


def raising(signum, _frame):
    raise Came(signal.Signals(signum).name)


def in_a_deferred_block(*sigs):
    """Each of ``sigs`` sent to this process, in turn, inside one deferred block."""
    with signals.deferred():
        for s in sigs:
            os.kill(os.getpid(), s)
            sum(range(10000))


@pytest.fixture
def handlers():
    before = {s: signal.getsignal(s) for s in (signal.SIGTERM, signal.SIGHUP)}
    yield
    for s, h in before.items():
        signal.signal(s, h)


def test_a_block_no_signal_interrupts_returns_its_value_and_restores_the_handlers(handlers):
    """(planted: the check `came and ...` as `came or ...` -> an IndexError after every block, fails)."""
    signal.signal(signal.SIGTERM, raising)
    with signals.deferred():
        done = sum(range(10))
    assert done == 45 and signal.getsignal(signal.SIGTERM) is raising


def test_a_signal_its_earlier_handler_ignored_stays_ignored(handlers):
    """SIGHUP ignored before the block: it comes during the block and nothing is raised after it (planted: `or`
    -> the ignore marker called, a TypeError, fails)."""
    signal.signal(signal.SIGHUP, signal.SIG_IGN)
    with signals.deferred():
        os.kill(os.getpid(), signal.SIGHUP)
        sum(range(10000))
    assert signal.getsignal(signal.SIGHUP) == signal.SIG_IGN


def test_of_two_signals_the_first_is_raised_by_its_own_handler(handlers):
    """SIGTERM then SIGHUP during the block: SIGTERM's handler raises after it (planted: came[1] -> SIGHUP's,
    fails)."""
    signal.signal(signal.SIGTERM, raising)
    signal.signal(signal.SIGHUP, raising)
    with pytest.raises(Came, match="^SIGTERM$"):
        in_a_deferred_block(signal.SIGTERM, signal.SIGHUP)


def test_a_signal_after_an_ignored_one_is_still_raised(handlers):
    """SIGHUP ignored before the block, then SIGHUP and SIGTERM during it: without the deferral SIGTERM would have
    raised, so it must raise after the block."""
    signal.signal(signal.SIGHUP, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, raising)
    with pytest.raises(Came, match="^SIGTERM$"):
        in_a_deferred_block(signal.SIGHUP, signal.SIGTERM)
