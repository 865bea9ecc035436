"""warpfly.signals.deferred: a signal during the block is held back and raised after it, as its handler would
have raised it (the Blender job renders each frame inside it: Cycles' Python swallowed a SIGTERM raised in it).
Each case runs in a fresh Python started as a terminal starts it: in full-suite runs the suite's process came to
ignore SIGINT after some earlier test (not yet found), and a child inherits that (tests/safety_cli.py)."""

import subprocess
import sys

from safety_cli import as_a_terminal_gives_it

SIGTERM_CASE = """
import os, signal
from warpfly import signals
from warpfly.errors import Terminated
signals.install()
reached = []
try:
    with signals.deferred():
        os.kill(os.getpid(), signal.SIGTERM)
        try:  # code inside that swallows exceptions, as Blender's does
            sum(range(10000))
        except BaseException:
            pass
        reached.append(True)
except Terminated:
    print("raised after", reached == [True], signal.getsignal(signal.SIGTERM) is signals.handler)
"""

SIGINT_CASE = """
import os, signal
from warpfly import signals
try:
    with signals.deferred():
        os.kill(os.getpid(), signal.SIGINT)
        sum(range(10000))
except KeyboardInterrupt:
    print("raised after", signal.getsignal(signal.SIGINT) is signal.default_int_handler)
"""


def run(code: str) -> str:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60,
                          preexec_fn=as_a_terminal_gives_it).stdout.strip()


def test_a_signal_in_the_block_is_raised_after_it():
    assert run(SIGTERM_CASE) == "raised after True True"


def test_ctrl_c_in_the_block_is_a_keyboard_interrupt_after_it():
    assert run(SIGINT_CASE) == "raised after True"
