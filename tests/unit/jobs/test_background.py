"""The malloc arena cap is applied on glibc and harmless elsewhere."""

from __future__ import annotations

import sys

from jobs.background import limit_malloc_arenas


def test_arena_cap_applies_on_linux() -> None:
    ok = limit_malloc_arenas(2)
    assert ok is (sys.platform.startswith("linux") and ok)
    if sys.platform.startswith("linux"):
        assert ok  # glibc's mallopt accepted M_ARENA_MAX
