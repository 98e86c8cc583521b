"""Ctrl-C and worker processes: only the parent process handles SIGINT.

A terminal sends Ctrl-C to every process of the foreground group, workers included. Workers
ignore it (:func:`worker_ignores_sigint`, their pool's initializer), and they are started
inside :func:`sigint_held`, so they inherit SIGINT blocked and no Ctrl-C can reach one
during its start-up imports, before it ignores SIGINT. The parent keeps what came back,
ends the workers and raises :func:`~decentral.errors.interrupted` (see
:mod:`decentral.experiments.backends.local`).
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator

_SIGINT = {signal.SIGINT}
_MASKS = hasattr(signal, "pthread_sigmask")  # POSIX; elsewhere nothing is held


@contextlib.contextmanager
def sigint_held() -> Iterator[None]:
    """Ctrl-C inside the block takes effect when it ends, not within it (a row is written
    whole, a worker is started whole); a process started inside inherits SIGINT blocked.

    Blocking SIGINT in this thread does not hold it back on its own: the kernel hands it to
    another thread (rich's refresh thread, say) and Python runs the handler here anyway. So
    the handler is swapped for one that notes the signal, which is raised again at the end.
    """
    caught: list[int] = []
    swap = threading.current_thread() is threading.main_thread()
    previous = (
        signal.signal(signal.SIGINT, lambda signum, _: caught.append(signum)) if swap else None
    )
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, _SIGINT) if _MASKS else None
    try:
        yield
    finally:
        if mask is not None:
            signal.pthread_sigmask(signal.SIG_SETMASK, mask)
        if swap:
            signal.signal(signal.SIGINT, previous if previous is not None else signal.SIG_DFL)
            if caught:
                signal.raise_signal(signal.SIGINT)  # now the previous handler runs


@contextlib.contextmanager
def sigint_ignored() -> Iterator[None]:
    """Ctrl-C is ignored inside the block: a second one while cleaning up after the first
    must not interrupt the cleanup. Only the main thread can set handlers; elsewhere this
    does nothing."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous if previous is not None else signal.SIG_DFL)


def worker_ignores_sigint() -> None:
    """A worker's initializer: ignore SIGINT, then unblock it (which drops a Ctrl-C that
    arrived during start-up); the parent ends the workers itself."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if _MASKS:
        signal.pthread_sigmask(signal.SIG_UNBLOCK, _SIGINT)


__all__ = ["sigint_held", "sigint_ignored", "worker_ignores_sigint"]
