"""warpfly.signals.deferred: a signal during the block is held back and raised after it, as its handler would
have raised it (the Blender job renders each frame inside it: Cycles' Python swallowed a SIGTERM raised in it)."""

import os
import signal

import pytest

from warpfly import signals
from warpfly.errors import Terminated


def test_a_signal_in_the_block_is_raised_after_it():
    previous = signals.install()
    try:
        reached = []
        with pytest.raises(Terminated):
            with signals.deferred():
                os.kill(os.getpid(), signal.SIGTERM)
                try:  # code inside that swallows exceptions, as Blender's does
                    sum(range(10000))
                except BaseException:
                    pass
                reached.append(True)
        assert reached == [True]  # the block ran to its end
        assert signal.getsignal(signal.SIGTERM) is signals.handler  # the handler is back
    finally:
        signals.restore(previous)
        signals._raised = 0  # (as a fresh process has it: later writers' signals.check() must not raise)


def test_ctrl_c_in_the_block_is_a_keyboard_interrupt_after_it():
    with pytest.raises(KeyboardInterrupt):
        with signals.deferred():
            os.kill(os.getpid(), signal.SIGINT)
            sum(range(10000))
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
