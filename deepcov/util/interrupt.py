"""Ctrl-C during training: stop between two steps, never inside one.

A KeyboardInterrupt raised wherever the signal lands can tear a library call apart (inside
TorchRL's loss it surfaces as an unrelated error) or a write in progress. ``deferred_interrupt``
turns SIGINT into a flag; the training loop calls ``check()`` between steps, which raises
KeyboardInterrupt there, so the last checkpoint stays the last complete one. A second Ctrl-C
interrupts at once.
"""

from __future__ import annotations

import signal
import threading
from contextlib import contextmanager


class DeferredInterrupt:
    """SIGINT's flag; ``check()`` raises KeyboardInterrupt once it is set."""

    def __init__(self):
        self.requested = False

    def _handler(self, signum, frame):
        if self.requested:
            raise KeyboardInterrupt  # asked twice: do not wait for the loop
        self.requested = True

    def check(self) -> None:
        if self.requested:
            raise KeyboardInterrupt


_active: DeferredInterrupt | None = None


@contextmanager
def deferred_interrupt():
    """Turn SIGINT into the flag for the duration of the block (main thread only; elsewhere a no-op).

    Nested blocks share the outermost flag, so a Ctrl-C during start-up (imports, building
    the learner) is seen by the first check of the training loop. A Ctrl-C after the last
    check still ends the block with KeyboardInterrupt.
    """
    global _active
    if _active is not None:
        yield _active
        return
    flag = DeferredInterrupt()
    if threading.current_thread() is not threading.main_thread():
        yield flag
        return
    previous = signal.signal(signal.SIGINT, flag._handler)
    _active = flag
    try:
        yield flag
    finally:
        _active = None
        signal.signal(signal.SIGINT, previous)
    flag.check()
