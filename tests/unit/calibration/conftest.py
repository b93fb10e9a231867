"""Synthetic cameras for the calibration tests (generated at test time)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from pipeline.calibration.model import Calibration
from pipeline.calibration.synthetic import make_camera, visible_points


@pytest.fixture()
def camera_factory() -> Callable[..., Calibration]:
    return make_camera


@pytest.fixture()
def points_factory() -> Callable[..., tuple[np.ndarray, np.ndarray]]:
    return visible_points


@pytest.fixture()
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)
