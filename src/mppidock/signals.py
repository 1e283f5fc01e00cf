"""Stop requests: SIGINT (Ctrl-C) and SIGTERM, handled alike.

:func:`stop_on_signals` (``mppidock.cli.main`` runs every command inside it) installs a
handler for both signals that records the request and raises ``KeyboardInterrupt`` at once.
Python may swallow an exception raised while a finalizer (``__del__``, a weakref callback)
happens to run, so the request is also kept: long-running loops call
:func:`check_interrupt` at safe points (a campaign between results, at least every second),
which raises ``KeyboardInterrupt`` again while a request is pending. An interrupt therefore
cannot be lost, only delayed to the next safe point.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)

_requested: list[int] = []  # signal numbers received while stop_on_signals is active


def interrupt_requested() -> bool:
    """A stop signal arrived inside :func:`stop_on_signals` (and was not yet cleared)."""
    return bool(_requested)


def check_interrupt() -> None:
    """Raise ``KeyboardInterrupt`` when a stop signal is pending (a safe point)."""
    if _requested:
        raise KeyboardInterrupt(f"signal {signal.Signals(_requested[0]).name}")


def _handler(signum, frame) -> None:
    _requested.append(signum)
    raise KeyboardInterrupt(f"signal {signal.Signals(signum).name}")


def _record(signum, frame) -> None:
    _requested.append(signum)


@contextlib.contextmanager
def _handlers(handler) -> Iterator[None]:
    """``handler`` for both stop signals while inside; the previous handlers after."""
    previous = {s: signal.getsignal(s) for s in STOP_SIGNALS}
    for s in STOP_SIGNALS:
        signal.signal(s, handler)
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h if h is not None else signal.SIG_DFL)


@contextlib.contextmanager
def stop_on_signals() -> Iterator[None]:
    """SIGINT and SIGTERM raise ``KeyboardInterrupt`` and are remembered while inside (only
    in the main thread; elsewhere a no-op). The previous handlers are restored after."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    _requested.clear()
    try:
        with _handlers(_handler):
            yield
    finally:
        _requested.clear()


@contextlib.contextmanager
def deferred_signals() -> Iterator[None]:
    """Inside, SIGINT and SIGTERM are only recorded (work that must not be cut in two, such
    as writing a study's trial, runs to its end); on leaving, a recorded one raises
    ``KeyboardInterrupt`` (:func:`check_interrupt`). Main thread only; elsewhere a no-op."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    try:
        with _handlers(_record):
            yield
    finally:
        check_interrupt()


__all__ = ["STOP_SIGNALS", "check_interrupt", "deferred_signals", "interrupt_requested",
           "stop_on_signals"]
