"""Ctrl-C during a compiled solver: seen, and passed on as `KeyboardInterrupt`.

CasADi checks for Ctrl-C between IPOPT iterations; the `KeyboardInterrupt` raised there is caught
inside the solver, which then returns normally with the status ``NonIpopt_Exception_Thrown``, so the
caller would take an interrupted run for a failed one (and the command line would write it over an
earlier good result). `watch_sigint` records that the signal came, so that the caller can raise
`KeyboardInterrupt` again once the solver has returned.

Dask's blocking calls (``future.result()``, ``client.cancel``) go through ``distributed.utils.sync``,
which, when a `KeyboardInterrupt` lands in its wait before its coroutine has started, leaves its
event loop a callback that fails with a ``NameError`` traceback (distributed 2026.11). Code that
waits on Dask therefore watches with ``defer=True``: the signal is only recorded, and the caller
raises `KeyboardInterrupt` at its next poll, between Dask's calls.
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
from collections.abc import Callable, Iterator


@contextlib.contextmanager
def watch_sigint(*, defer: bool = False) -> Iterator[Callable[[], bool]]:
    """Within the block, Ctrl-C is recorded (and raised as usual); yields ``interrupted()``.

    With ``defer``, it is recorded only: the caller raises `KeyboardInterrupt` where
    ``interrupted()`` is true. Outside the main thread (where no signal handler can be set)
    nothing is recorded.
    """
    received = []
    if threading.current_thread() is not threading.main_thread():
        yield lambda: False
        return
    previous = signal.getsignal(signal.SIGINT)

    def handler(signum, frame):
        received.append(signum)
        if defer:
            return
        if callable(previous):
            previous(signum, frame)
        else:
            raise KeyboardInterrupt

    previous_hook = sys.unraisablehook

    def unraisable(info) -> None:
        # a Ctrl-C that lands in a callback Python cannot raise from (a weakref callback of
        # the import system, a finaliser) would be printed as "Exception ignored ... Traceback"
        # and dropped: it is recorded above, and the caller raises it again
        if not isinstance(info.exc_value, KeyboardInterrupt):
            previous_hook(info)

    signal.signal(signal.SIGINT, handler)
    sys.unraisablehook = unraisable
    try:
        yield lambda: bool(received)
    finally:
        signal.signal(signal.SIGINT, previous)
        sys.unraisablehook = previous_hook
