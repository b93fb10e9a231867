"""Shared tiny scenarios for the generator tests (built once per session)."""

from __future__ import annotations

import pytest

from pipeline.synth import Scenario, build_scenario

TINY_SIZE = (384, 216)
TINY_SECONDS = 5.0


@pytest.fixture(scope="session")
def tiny() -> Scenario:
    """A 5 s 384x216 scenario (seed 3)."""
    return build_scenario(seed=3, seconds=TINY_SECONDS, size=TINY_SIZE, fps=15.0)
