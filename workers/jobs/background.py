"""Thread helpers of the workers: a bounded background iterator, and the malloc arena cap
that keeps a multi-threaded process's peak memory flat."""

from __future__ import annotations

import queue
import threading
from collections.abc import Iterator
from typing import Any, Generic, TypeVar

T = TypeVar("T")
_END = object()


class BackgroundIter(Iterator[T], Generic[T]):
    """The items of ``it``, produced in a daemon thread up to ``depth`` items ahead.

    The thread starts at once (not at the first ``next``), so work that releases the GIL
    (decoding, OpenCV drawing, encoding) overlaps with whatever the caller does before it
    consumes, such as importing the analysis modules. The order is unchanged; an exception
    raised by ``it`` is re-raised here after the items before it; :meth:`close` (also on
    leaving a ``with`` block, or when the consumer stops early) stops and joins the thread.

    Parameters
    ----------
    it : iterator
    depth : int
        Queue size (at least 1).
    name : str
        Thread name.
    """

    def __init__(self, it: Iterator[T], depth: int, name: str = "simt-background") -> None:
        self._q: queue.Queue[Any] = queue.Queue(maxsize=max(1, depth))
        self._stop = threading.Event()
        self._done = False
        self._it = it
        self._th = threading.Thread(target=self._produce, name=name, daemon=True)
        self._th.start()

    def _produce(self) -> None:
        try:
            for item in self._it:
                while not self._stop.is_set():
                    try:
                        self._q.put(item, timeout=0.1)
                        break
                    except queue.Full:
                        continue
                if self._stop.is_set():
                    return
            self._q.put(_END)
        except BaseException as exc:  # forwarded to the consumer
            self._q.put(exc)

    def __iter__(self) -> BackgroundIter[T]:
        return self

    def __next__(self) -> T:
        if self._done:
            raise StopIteration
        item = self._q.get()
        if item is _END:
            self.close()
            raise StopIteration
        if isinstance(item, BaseException):
            self.close()
            raise item
        return item

    def close(self) -> None:
        """Stop the producer thread and wait for it (idempotent)."""
        self._done = True
        self._stop.set()
        while self._th.is_alive():  # unblock a producer waiting on a full queue
            try:
                self._q.get_nowait()
            except queue.Empty:
                self._th.join(timeout=0.05)

    def __enter__(self) -> BackgroundIter[T]:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        if not self._done:
            self._stop.set()


def background_iter(
    it: Iterator[T], depth: int, name: str = "simt-background"
) -> BackgroundIter[T]:
    """Start a :class:`BackgroundIter` over ``it`` (see there)."""
    return BackgroundIter(it, depth, name)


def limit_malloc_arenas(n: int = 2) -> bool:
    """Cap glibc's per-thread malloc arenas (``M_ARENA_MAX``) for this process.

    Decoder, analysis and picture threads each get an arena by default (up to 8 per core);
    memory freed in one is not reused by another, so the peak RSS grows with the number of
    threads and with timing. Call this before starting threads. Returns False where it does
    not apply (not glibc).
    """
    import ctypes
    import ctypes.util
    import sys

    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        m_arena_max = -8
        return bool(libc.mallopt(m_arena_max, int(n)))
    except (OSError, AttributeError):
        return False
