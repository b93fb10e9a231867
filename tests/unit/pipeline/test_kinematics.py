"""The robust path smoother (``pipeline.kinematics.path_kinematics``)."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.kinematics import KinematicsParams, path_kinematics, smooth_kinematics

FPS = 30.0


def _quantised(d: np.ndarray, mpp: float) -> np.ndarray:
    """Distances as a front tracked to whole pixels of ``mpp`` metres would give them."""
    return np.round(d / mpp) * mpp


def test_exact_for_constant_acceleration() -> None:
    # the jerk penalty is zero on a quadratic: the fit is the data, speeds exact
    t = np.arange(120) / FPS
    d = 3.0 + 8.0 * t + 0.5 * 1.5 * t**2
    out = path_kinematics(t, d, np.full(t.size, 0.05))
    np.testing.assert_allclose(out["distance_m"], d, atol=1e-6)
    inner = slice(2, -2)  # np.gradient is one-sided at the ends
    np.testing.assert_allclose(out["speed_mps"][inner], (8.0 + 1.5 * t)[inner], rtol=1e-4)
    np.testing.assert_allclose(out["accel_mps2"][5:-5], 1.5, atol=1e-3)


def test_far_field_pixels_constant_speed() -> None:
    # 10 m/s through pixels of 0.3 m (the far part of a scanline): ±0.15 m of rounding
    t = np.arange(150) / FPS
    d = _quantised(10.0 * t + 0.07, 0.3)
    v = path_kinematics(t, d, np.full(t.size, 0.3))["speed_mps"]
    assert np.median(np.abs(v[15:-15] - 10.0)) < 0.15
    # the 1 s Savitzky–Golay fit of the same samples is several times worse
    sg = smooth_kinematics(t, d[:, None], KinematicsParams())["speed_mps"]
    assert np.median(np.abs(sg[15:-15] - 10.0)) > 2.0 * np.median(np.abs(v[15:-15] - 10.0))


def test_a_stall_and_catch_up_bends_the_speed_less_than_least_squares() -> None:
    # a tracked front that holds 0.4 s on a stripe, then catches up with its vehicle
    t = np.arange(180) / FPS
    truth = 7.0 * t
    d = truth.copy()
    hold = (t >= 2.5) & (t < 2.9)
    d[hold] = truth[np.flatnonzero(hold)[0]]
    mpp = np.full(t.size, 0.05)
    robust = path_kinematics(t, d, mpp)["speed_mps"]
    plain = path_kinematics(t, d, mpp, params=KinematicsParams(huber_k=1e9))["speed_mps"]
    err_r = np.median(np.abs(robust - 7.0) / 7.0)
    err_p = np.median(np.abs(plain - 7.0) / 7.0)
    assert err_r < 0.01
    assert err_r < 0.5 * err_p


def test_inferred_samples_weigh_little() -> None:
    # a bridged stretch whose fronts were held where the occlusion began
    t = np.arange(150) / FPS
    truth = 12.0 * t
    d = truth.copy()
    gap = (t > 2.0) & (t < 3.0)
    d[gap] = truth[np.flatnonzero(gap)[0]]
    mpp = np.full(t.size, 0.05)
    flagged = path_kinematics(t, d, mpp, measured=~gap)["speed_mps"]
    unflagged = path_kinematics(t, d, mpp)["speed_mps"]
    assert np.max(np.abs(flagged[gap] - 12.0)) < 0.5 * np.max(np.abs(unflagged[gap] - 12.0))
    assert np.median(np.abs(flagged - 12.0)) < 0.05


def test_where_an_inferred_front_lies_barely_moves_the_speeds() -> None:
    # 2 s of a car accelerating from 4 m/s were not measured (a filled blind spot): whether
    # those fronts hold at the block's end or follow the car, the fit bridges the stretch
    # by the motion measured around it
    t = np.arange(150) / FPS
    truth = 4.0 * t + 0.5 * t**2
    mpp = np.full(t.size, 0.5)
    gap = (t >= 1.5) & (t < 3.5)
    held = truth.copy()
    held[gap] = truth[np.flatnonzero(gap)[-1] + 1]
    spread = {}
    for w in (KinematicsParams().inferred_weight, 0.05):
        p = KinematicsParams(inferred_weight=w)
        a = path_kinematics(t, truth, mpp, measured=~gap, params=p)["speed_mps"]
        b = path_kinematics(t, held, mpp, measured=~gap, params=p)["speed_mps"]
        spread[w] = float(np.max(np.abs(a - b)))
    w0 = KinematicsParams().inferred_weight
    assert spread[w0] < 0.005  # m/s
    assert spread[w0] < 0.1 * spread[0.05]


def test_a_head_extrapolated_at_constant_speed_takes_the_measured_acceleration() -> None:
    # a car accelerating away from a queue, first measured 2 s after it entered; the engine's
    # head goes back to the entry at the first measured speed
    t = np.arange(180) / FPS
    truth_v = 2.0 + 1.5 * t
    d = 2.0 * t + 0.75 * t**2
    first = np.flatnonzero(t >= 2.0)[0]
    d_head = d[first] - truth_v[first] * (t[first] - t[:first])
    d = np.concatenate([d_head, d[first:]])
    measured = t >= 2.0
    mpp = np.full(t.size, 0.1)
    head = ~measured
    v = path_kinematics(t, d, mpp, measured=measured)["speed_mps"]
    as_inferred = path_kinematics(
        t, d, mpp, measured=measured, params=KinematicsParams(head_weight=0.05)
    )["speed_mps"]
    err = np.median(np.abs(v[head] - truth_v[head]) / truth_v[head])
    err_inferred = np.median(np.abs(as_inferred[head] - truth_v[head]) / truth_v[head])
    assert err < 0.05
    assert err < 0.25 * err_inferred
    # the measured part is unchanged
    ok = t > 2.5
    np.testing.assert_allclose(v[ok][:-3], truth_v[ok][:-3], rtol=0.02)


def test_dropped_frames_and_nan_rows() -> None:
    t = np.arange(200) / FPS
    d = 9.0 * t
    keep = np.ones(t.size, bool)
    keep[[30, 31, 32, 90, 140]] = False  # dropped frames: irregular time stamps
    out = path_kinematics(t[keep], d[keep], np.full(keep.sum(), 0.1))
    np.testing.assert_allclose(out["speed_mps"][2:-2], 9.0, rtol=1e-4)
    dn = d.copy()
    dn[50] = np.nan
    out = path_kinematics(t, dn)
    assert np.isnan(out["speed_mps"][50]) and np.isnan(out["distance_m"][50])
    assert np.all(np.isfinite(np.delete(out["speed_mps"], 50)))
    short = path_kinematics([0.0, 0.1, 0.2], [0.0, 1.0, 2.0])
    np.testing.assert_allclose(short["speed_mps"], 10.0)


def test_standing_vehicle_has_no_negative_speed() -> None:
    t = np.arange(240) / FPS
    d = np.where(t < 4.0, np.minimum(6.0 * t - 0.75 * t**2, 12.0), 12.0)  # brakes to a halt
    d = _quantised(d, 0.1)
    out = path_kinematics(t, d, np.full(t.size, 0.1))
    assert np.all(out["speed_mps"] >= 0.0)
    assert np.median(out["speed_mps"][t > 5.0]) < 0.1


def test_bad_input_is_refused() -> None:
    with pytest.raises(ValueError, match="samples"):
        path_kinematics([0.0, 1.0], [0.0])
    with pytest.raises(ValueError, match="samples"):
        path_kinematics([0.0, 1.0], [0.0, 1.0], measured=[True])
    with pytest.raises(ValueError, match="increasing"):
        path_kinematics([0.0, 2.0, 1.0, 3.0, 4.0, 5.0], np.arange(6.0))
