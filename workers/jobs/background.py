"""Thread helpers of the workers: a bounded background iterator, and the malloc arena cap
that keeps a multi-threaded process's peak memory flat."""

from __future__ import annotations

import queue
import threading
from collections.abc import Iterator
from typing import Any, TypeVar

T = TypeVar("T")
_END = object()


def background_iter(it: Iterator[T], depth: int, name: str = "simt-background") -> Iterator[T]:
    """Yield the items of ``it``, produced in a daemon thread up to ``depth`` items ahead.

    Work that releases the GIL (decoding, OpenCV drawing, encoding) then overlaps with the
    consumer. The order is unchanged; an exception raised by ``it`` is re-raised here after
    the items before it; closing the returned generator stops and joins the thread.

    Parameters
    ----------
    it : iterator
    depth : int
        Queue size (at least 1).
    name : str
        Thread name.
    """
    q: queue.Queue[Any] = queue.Queue(maxsize=max(1, depth))
    stop = threading.Event()

    def produce() -> None:
        try:
            for item in it:
                while not stop.is_set():
                    try:
                        q.put(item, timeout=0.1)
                        break
                    except queue.Full:
                        continue
                if stop.is_set():
                    return
            q.put(_END)
        except BaseException as exc:  # forwarded to the consumer
            q.put(exc)

    th = threading.Thread(target=produce, name=name, daemon=True)
    th.start()
    try:
        while True:
            item = q.get()
            if item is _END:
                return
            if isinstance(item, BaseException):
                raise item
            yield item
    finally:
        stop.set()
        while th.is_alive():  # unblock a producer waiting on a full queue
            try:
                q.get_nowait()
            except queue.Empty:
                th.join(timeout=0.05)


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
