"""The malloc arena cap that keeps the peak memory of `simt process` flat."""

from __future__ import annotations

import sys

import pytest

from jobs.background import limit_malloc_arenas


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc only")
def test_arena_cap_is_accepted_by_glibc() -> None:
    assert limit_malloc_arenas(2) is True
