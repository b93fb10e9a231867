"""Background iterator (decode-ahead, synth rendering) and the malloc arena cap."""

from __future__ import annotations

import sys
import threading
from collections.abc import Iterator

import pytest

from jobs.background import background_iter, limit_malloc_arenas
from pipeline.errors import VideoError


def _items(n: int, fail_at: int | None = None) -> Iterator[int]:
    for i in range(n):
        if i == fail_at:
            raise VideoError(f"truncated after frame {i}")
        yield i


def test_items_arrive_in_order() -> None:
    assert list(background_iter(_items(1000), 16)) == list(range(1000))


def test_decoder_error_is_raised_in_the_consumer_after_the_good_frames() -> None:
    got: list[int] = []
    with pytest.raises(VideoError, match="truncated after frame 37"):
        for x in background_iter(_items(100, fail_at=37), 8):
            got.append(x)
    assert got == list(range(37))


def test_consumer_stopping_early_ends_the_decoder_thread() -> None:
    before = threading.active_count()
    it = background_iter(_items(10**9), 4)
    assert next(it) == 0
    it.close()  # generator finaliser: sets the stop flag and joins
    assert threading.active_count() == before


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc only")
def test_arena_cap_is_accepted_by_glibc() -> None:
    assert limit_malloc_arenas(2) is True
