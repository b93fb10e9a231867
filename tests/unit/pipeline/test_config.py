"""EngineParams: every field bounded and typed, checked when the parameters are made."""

from __future__ import annotations

import dataclasses

import pytest

from pipeline.config import EngineParams
from pipeline.errors import ParamsError


def test_defaults_are_valid_and_typed() -> None:
    p = EngineParams()
    for f in dataclasses.fields(p):
        assert type(getattr(p, f.name)).__name__ == f.type, f.name


@pytest.mark.parametrize(
    ("values", "message"),
    [
        ({"window_s": 1.0}, "window_s must be >= 5.0"),
        ({"dedup_overlap": 0.0}, "dedup_overlap must be > 0.0"),
        ({"window_s": "120"}, "window_s: expected a number"),
        ({"window_s": float("nan")}, "window_s: expected a finite number"),
        ({"window_splits": 1.5}, "window_splits: expected a whole number"),
        ({"window_splits": True}, "window_splits: expected a number"),
        ({"chroma": 1}, "chroma: expected true or false"),
        ({"canny_low": 400}, "canny_low must be smaller than canny_high"),
    ],
)
def test_bad_values_are_refused_with_the_field_name(values: dict, message: str) -> None:
    with pytest.raises(ParamsError, match=message):
        EngineParams(**values)


def test_from_dict_refuses_unknown_names_and_non_objects() -> None:
    with pytest.raises(ParamsError, match="windw_s"):
        EngineParams.from_dict({"windw_s": 60})
    with pytest.raises(ParamsError, match="JSON object"):
        EngineParams.from_dict([1, 2])
    p = EngineParams.from_dict({"window_s": 60, "window_splits": 2.0})
    assert p.window_s == 60.0 and isinstance(p.window_s, float)
    assert p.window_splits == 2 and isinstance(p.window_splits, int)


def test_params_are_frozen_and_comparable() -> None:
    p = EngineParams()
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.window_s = 10.0  # type: ignore[misc]
    assert dataclasses.replace(p, window_s=60.0) == EngineParams(window_s=60.0)
    assert EngineParams.from_dict(p.as_dict()) == p
    assert isinstance(ParamsError("x"), ValueError)
