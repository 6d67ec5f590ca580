"""Stopping a build: SIGINT, SIGTERM and SIGHUP each end it with one line and the shell's exit status (130, 143,
129), its workers gone and every finished result in the cache.

:func:`handle_signals` installs one handler for the three.  The first signal raises :class:`Stopped` (a
``KeyboardInterrupt``) in the main thread; later ones are ignored, so a second Ctrl-C cannot kill the process
while it cleans up.  A signal that lands inside a finaliser (``__del__``, a weakref callback) is swallowed by
Python there, so the build also checks :func:`raise_if_stopped` between calls, and the command line checks
:func:`stopped` once the build returns; the "Exception ignored" note Python would print for it is suppressed.
While a build swaps its output into place (:func:`deferred_signals`) a signal is noted and acted on after.
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
from collections.abc import Iterator

#: The signals that stop a build, and the exit status of each (128 + its number, as a shell reports it).
EXIT_STATUS = {signal.SIGINT: 130, signal.SIGTERM: 143, signal.SIGHUP: 129}

_received: int | None = None
_deferring = 0


class Stopped(KeyboardInterrupt):
    """A build stopped by a signal."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum

    @property
    def status(self) -> int:
        return EXIT_STATUS.get(self.signum, 128 + self.signum)


def _handler(signum: int, frame) -> None:
    global _received
    if _received is not None:
        return  # already stopping
    _received = signum
    if _deferring:
        return  # deferred_signals() raises it when its block ends
    raise Stopped(signum)


def _quiet_unraisable(default):
    def hook(unraisable) -> None:
        if isinstance(unraisable.exc_value, KeyboardInterrupt):
            return  # the signal hit a finaliser; raise_if_stopped() takes it from here
        default(unraisable)

    return hook


def handle_signals() -> None:
    """Install the handler for SIGINT, SIGTERM and SIGHUP (in the main thread; elsewhere it does nothing)."""
    global _received
    if threading.current_thread() is not threading.main_thread():
        return
    _received = None
    for signum in EXIT_STATUS:
        signal.signal(signum, _handler)
    if not getattr(sys.unraisablehook, "_replication", False):
        hook = _quiet_unraisable(sys.unraisablehook)
        hook._replication = True
        sys.unraisablehook = hook


def stopped() -> Stopped | None:
    """The stop that a signal asked for, if one did."""
    return None if _received is None else Stopped(_received)


def raise_if_stopped() -> None:
    """Raise :class:`Stopped` if a signal arrived (one swallowed by a finaliser included)."""
    if _received is not None:
        raise Stopped(_received)


@contextlib.contextmanager
def deferred_signals() -> Iterator[None]:
    """Hold SIGINT, SIGTERM and SIGHUP off for the block (a few renames) and stop when it ends.  The handler notes
    the signal and returns (blocking the signal would not do: the kernel may hand it to another thread)."""
    global _deferring
    _deferring += 1
    try:
        yield
    finally:
        _deferring -= 1
        if not _deferring and _received is not None:
            raise Stopped(_received)


def ignore_signals() -> None:
    """Ignore the three from now on: in a worker process, which leaves them to the parent (it kills its
    workers); in a process that is stopping, so that a second signal cannot kill it while Python shuts down
    (Python restores the default handlers then, but keeps an ignored signal ignored)."""
    for signum in EXIT_STATUS:
        signal.signal(signum, signal.SIG_IGN)

