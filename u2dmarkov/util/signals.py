"""SIGINT and SIGTERM around critical sections of a command (the main thread only).

* :func:`sigterm_raises`: SIGTERM raises :class:`Terminated` in the main thread, as SIGINT
  raises ``KeyboardInterrupt``, so that a command cleans up (kills its workers, closes its
  client) and exits with one line instead of dying where it stands.
* :func:`deferred`: both signals are noted, not raised, inside the block and raised when
  it ends.  For blocks that must not be cut in the middle: an import (an interrupt inside
  an ``exec`` -- SciPy's imports run some -- makes the interpreter end by SIGINT even after
  the command caught it), starting a worker process (cut while its start-up data is being
  written, the child prints a traceback of its own).  Blocking the signals would not do:
  NumPy's BLAS threads, which do not block them, would take them.
* :func:`ignored`: both ignored, for a bounded cleanup after a stop (a second Ctrl-C must
  not leave it half done); ``keep=True`` leaves them ignored (the command is ending).

Outside the main thread (where Python cannot set handlers) each is a no-op.
"""
from __future__ import annotations

import contextlib
import signal
import threading

__all__ = ["Terminated", "sigterm_raises", "deferred", "ignored"]

_BOTH = (signal.SIGINT, signal.SIGTERM)


class Terminated(BaseException):
    """SIGTERM, raised in the main thread (:func:`sigterm_raises`, :func:`deferred`)."""


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def _raise_terminated(signum, frame):
    raise Terminated


@contextlib.contextmanager
def sigterm_raises():
    """SIGTERM raises :class:`Terminated` inside the block.

    Examples
    --------
    >>> import os
    >>> try:
    ...     with sigterm_raises():
    ...         os.kill(os.getpid(), signal.SIGTERM)
    ...         print("not reached")
    ... except Terminated:
    ...     print("terminated")
    terminated
    """
    if not _main_thread():
        yield
        return
    old = signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


@contextlib.contextmanager
def deferred():
    """SIGINT and SIGTERM noted inside the block and raised when it ends
    (``KeyboardInterrupt``, :class:`Terminated`: the first one noted).

    Examples
    --------
    >>> import os
    >>> try:
    ...     with deferred():
    ...         os.kill(os.getpid(), signal.SIGINT)
    ...         print("the block ends")
    ... except KeyboardInterrupt:
    ...     print("then the interrupt")
    the block ends
    then the interrupt
    """
    if not _main_thread():
        yield
        return
    noted = []
    old = {s: signal.signal(s, lambda signum, frame: noted.append(signum)) for s in _BOTH}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)
    if noted:
        raise KeyboardInterrupt if noted[0] == signal.SIGINT else Terminated


@contextlib.contextmanager
def ignored(keep=False):
    """SIGINT and SIGTERM ignored inside the block (and after it with ``keep``)."""
    if not _main_thread():
        yield
        return
    old = {s: signal.signal(s, signal.SIG_IGN) for s in _BOTH}
    try:
        yield
    finally:
        if not keep:
            for s, h in old.items():
                signal.signal(s, h)
