"""Adjacent-lane invaders with a calibrated camera: does a front pixel look through a body?"""

from __future__ import annotations

import numpy as np

from pipeline.calibration.synthetic import make_camera
from pipeline.engine import EngineTrack, deduplicate
from pipeline.invaders import BodyBox, lane_directions, rays_through_body


def _camera():  # type: ignore[no-untyped-def]
    # 12 m pole, looking north (+y) down the lanes, f 1800 px at 2704x1520
    return make_camera(yaw=0.0, tilt=62.0, height=12.0, centre_xy=(0.0, -20.0))


def _pixels(cam, local: np.ndarray) -> np.ndarray:  # type: ignore[no-untyped-def]
    return np.asarray(cam.project(local + cam.origin), dtype=np.float64)


def test_ray_through_the_body_of_the_vehicle_beside() -> None:
    cam = _camera()
    e = np.array([[0.0, 1.0, 0.0]])  # lanes run north
    front = _pixels(cam, np.array([[0.0, 10.0, 0.0]]))  # lane A's vehicle front on the ground
    # the top of that vehicle (2.5 m up, 2 m behind its front) seen on lane B's line of sight
    top = _pixels(cam, np.array([[0.0, 8.0, 2.5]]))
    assert rays_through_body(cam, top, front, e, BodyBox()).tolist() == [True]
    # a car on the ground of the next lane (3.5 m east) is beside the box, not in it
    beside = _pixels(cam, np.array([[3.5, 10.0, 0.0]]))
    assert rays_through_body(cam, beside, front, e, BodyBox()).tolist() == [False]
    # the road behind the vehicle (nearer the camera) is not hidden by it; the road beyond it
    # is (the camera looks over the roof)
    behind = _pixels(cam, np.array([[0.0, -2.0, 0.0]]))
    assert rays_through_body(cam, behind, front, e, BodyBox()).tolist() == [False]
    beyond = _pixels(cam, np.array([[0.0, 16.0, 0.0]]))
    assert rays_through_body(cam, beyond, front, e, BodyBox()).tolist() == [True]


def test_box_is_in_metres_whatever_the_crs_unit() -> None:
    cam = _camera()
    e = np.array([[0.0, 1.0, 0.0]])
    front = _pixels(cam, np.array([[0.0, 10.0, 0.0]]))
    beside = _pixels(cam, np.array([[3.5, 10.0, 0.0]]))
    assert rays_through_body(cam, beside, front, e, BodyBox()).tolist() == [False]
    # the same numbers read as US survey feet: the 2.2 m wide box is 7.2 units wide
    assert rays_through_body(cam, beside, front, e, BodyBox(), 1200 / 3937).tolist() == [True]


def test_lane_directions_follow_the_scanline_on_the_ground() -> None:
    cam = _camera()
    ground = np.column_stack([np.zeros(60), np.linspace(5.0, 30.0, 60), np.zeros(60)])
    pix = np.rint(_pixels(cam, ground)).astype(np.int64)
    d = lane_directions(cam, pix, np.array([10.0, 30.0, 50.0]))
    assert np.allclose(d[:, 1], 1.0, atol=0.02) and np.allclose(d[:, 2], 0.0)


def _track(sid: str, rows: np.ndarray, uv: np.ndarray, strength: float) -> EngineTrack:
    n = rows.size
    return EngineTrack(
        scanline_id=sid,
        frames=np.arange(n, dtype=np.int64),
        s_px=rows.astype(np.float64),
        u=uv[:, 0],
        v=uv[:, 1],
        rear_s_px=np.full(n, np.nan),
        strength=strength,
        exited=True,
        rows=rows.astype(np.float64),
    )


def test_deduplicate_asks_the_body_test_when_calibrated() -> None:
    """A rigidly locked pair is an invader for the pixel test; the body test decides."""
    n = 120
    s = np.linspace(0.0, 600.0, n)
    a = _track("A", s, np.column_stack([np.full(n, 100.0), s]), 100.0)
    b = _track("B", s + 5, np.column_stack([np.full(n, 150.0), s + 5]), 50.0)
    polys = {"A": np.array([[100.0, 0.0], [100.0, 1000.0]]), "B": np.array([[150.0, 0.0], [150.0, 1000.0]])}
    seen: list[tuple[str, str, int]] = []

    def body(weak: EngineTrack, strong: EngineTrack, frames: np.ndarray) -> float | None:
        seen.append((weak.scanline_id, strong.scanline_id, int(frames.size)))
        return verdict

    verdict: float | None = 0.0
    assert len(deduplicate([a, b], polys, 120.0, 120.0, 0.8, 1.0, 15.0)) == 1  # pixels only
    assert len(deduplicate([a, b], polys, 120.0, 120.0, 0.8, 1.0, 15.0, body=body)) == 2
    assert seen[-1][:2] == ("B", "A") and seen[-1][2] > 100
    verdict = 0.9
    out = deduplicate([a, b], polys, 120.0, 120.0, 0.8, 1.0, 15.0, body=body)
    assert [t.scanline_id for t in out] == ["A"]
    verdict = None  # unknown (ground not hit): back to the pixel test
    assert len(deduplicate([a, b], polys, 120.0, 120.0, 0.8, 1.0, 15.0, body=body)) == 1


def _lane_track(cam, y: np.ndarray, exited: bool, strength: float, f0: int = 0) -> EngineTrack:  # type: ignore[no-untyped-def]
    """A front moving along the lane x = 0 on the ground (rows = 10 px per metre)."""
    uv = _pixels(cam, np.column_stack([np.zeros(y.size), y, np.zeros(y.size)]))
    t = _track("A", 10.0 * y, uv, strength)
    t.frames = t.frames + f0
    t.exited = exited
    return t


def test_waiting_fronts_closer_than_a_car_are_one_vehicle() -> None:
    from pipeline.engine import merge_standing_edges

    cam = _camera()
    wait = np.full(90, 20.0)
    # a front entering at the first row, driving up and waiting at 20 m (3 s), then leaving
    real = _lane_track(cam, np.concatenate([np.linspace(0.0, 20.0, 60), wait, np.linspace(20.0, 60.0, 40)]), True, 100.0)
    # the roof edge of the same vehicle, 2 m behind it while it waits, lost when it leaves
    edge = _lane_track(cam, np.full(90, 18.0), False, 300.0, f0=60)
    out = merge_standing_edges([real, edge], cam, 4.5, 30)
    assert len(out) == 1 and out[0].exited and out[0].rows[0] == 0.0  # the complete track wins
    # a real follower waits 7 m behind: two vehicles
    follower = _lane_track(cam, np.full(90, 13.0), False, 300.0, f0=60)
    assert len(merge_standing_edges([real, follower], cam, 4.5, 30)) == 2


def test_merged_fragment_keeps_the_exit_of_the_other() -> None:
    from pipeline.engine import merge_standing_edges

    cam = _camera()
    # the approach and wait, tracked alone (lost when the vehicle left)...
    first = _lane_track(cam, np.concatenate([np.linspace(0.0, 20.0, 60), np.full(90, 20.0)]), False, 50.0)
    # ...and a track born on the waiting vehicle 1 m ahead that follows it out
    second = _lane_track(cam, np.concatenate([np.full(60, 21.0), np.linspace(21.0, 60.0, 40)]), True, 40.0, f0=90)
    out = merge_standing_edges([first, second], cam, 4.5, 30)
    assert len(out) == 1
    t = out[0]
    assert t.exited and t.rows[0] == 0.0 and int(t.frames[-1]) == 189
    assert np.all(np.diff(t.frames) == 1) and np.all(np.diff(t.rows) >= 0)


def _platoon_runs(n: int, gap_rows: int) -> tuple[tuple[np.ndarray, ...], tuple[np.ndarray, ...]]:
    """Two vehicles 20 rows long driving at 3 rows/frame, ``gap_rows`` apart (front to
    front), merged into one strand; the less merged mask shows the follower's front."""
    cols, st, en, fcols, fst, fen = [], [], [], [], [], []
    for t in range(n):
        lead = 25 + 3 * t
        fol = lead - gap_rows
        if lead >= 300:
            break
        a = max(0, fol - 20)
        cols.append(t)
        st.append(a)
        en.append(lead)
        if fol > 0:
            fcols += [t, t]
            fst += [a, max(a, lead - 20)]
            fen += [fol, lead]
        else:
            fcols.append(t)
            fst.append(max(0, lead - 20))
            fen.append(lead)
    i64 = lambda x: np.asarray(x, dtype=np.int64)  # noqa: E731
    return (i64(cols), i64(st), i64(en)), (i64(fcols), i64(fst), i64(fen))


def test_calibrated_tracker_finds_the_follower_hidden_in_a_moving_platoon() -> None:
    from pipeline.config import EngineParams
    from pipeline.trajectory import Tracker, keep_track

    p = EngineParams(start_birth_s=0.0)
    runs, fine = _platoon_runs(120, gap_rows=40)

    def tracks(ground: bool) -> int:
        tr = Tracker(300, 30.0, p)
        if ground:
            tr.ground_m = np.arange(300, dtype=np.float64) * 0.5  # 40 rows = 20 m apart
        tr.step_block(0, 120, *runs, fine)
        return sum(keep_track(r, 300, 30.0, p) and r.exited for r in tr.finish())

    assert tracks(ground=False) == 1  # pixels only: the follower's strand never shows alone
    assert tracks(ground=True) == 2
    # a second front 10 m behind (an inner edge of a bus) starts nothing
    runs, fine = _platoon_runs(120, gap_rows=20)
    tr = Tracker(300, 30.0, p)
    tr.ground_m = np.arange(300, dtype=np.float64) * 0.5
    tr.step_block(0, 120, *runs, fine)
    assert sum(keep_track(r, 300, 30.0, p) for r in tr.finish()) == 1


def test_scanline_above_the_horizon_gets_no_ground_map() -> None:
    from pipeline.engine import _ground_arclength

    cam = _camera()
    on_road = np.rint(_pixels(cam, np.column_stack([np.zeros(50), np.linspace(5, 30, 50), np.zeros(50)])))
    g = _ground_arclength(cam, on_road.astype(np.int64))
    assert g is not None and g[0] == 0.0 and abs(g[-1] - 25.0) < 0.5
    # a camera looking near the horizon: a line drawn above it never meets the road
    flat = make_camera(yaw=0.0, tilt=85.0, height=12.0)
    v_sky = int(flat.horizon_v(1350.0)) - 20
    assert v_sky > 0
    sky = np.column_stack([np.arange(1300, 1350), np.full(50, v_sky)]).astype(np.int64)
    assert _ground_arclength(flat, sky) is None


def test_driving_fronts_closer_than_a_car_are_one_vehicle() -> None:
    from pipeline.engine import merge_moving_edges

    cam = _camera()
    y = np.linspace(0.0, 60.0, 120)  # 15 m/s at 30 fps
    real = _lane_track(cam, y, True, 100.0)
    # an inner edge of the same car, 1.5 m behind its front, tracked from 1 s in
    edge = _lane_track(cam, y[30:100] - 1.5, False, 300.0, f0=30)
    out = merge_moving_edges([real, edge], cam, 3.0, 30)
    assert len(out) == 1 and out[0].exited and out[0].rows[0] == 0.0  # the complete track wins
    # a follower 7 m behind is a car of its own; so is one that drives only 20 frames alongside
    follower = _lane_track(cam, y[30:100] - 7.0, False, 300.0, f0=30)
    assert len(merge_moving_edges([real, follower], cam, 3.0, 30)) == 2
    short = _lane_track(cam, y[30:50] - 1.5, False, 300.0, f0=30)
    assert len(merge_moving_edges([real, short], cam, 3.0, 30)) == 2
    # waiting fronts are merge_standing_edges' business, not this rule's
    wait = _lane_track(cam, np.full(90, 20.0), False, 10.0)
    wait2 = _lane_track(cam, np.full(90, 19.0), False, 10.0)
    assert len(merge_moving_edges([wait, wait2], cam, 3.0, 30)) == 2


def test_driving_fronts_too_close_for_their_speed_are_one_vehicle() -> None:
    from pipeline.engine import merge_moving_edges

    cam = _camera()
    y = np.linspace(0.0, 40.0, 120)  # 10 m/s at 30 fps
    real = _lane_track(cam, y + 4.0, True, 100.0)
    # a second edge of the same vehicle, 4 m behind its front all the way
    edge = _lane_track(cam, y, True, 50.0)
    # speed-blind (3 m): kept as two; with 0.15 s at 10 m/s (3 + 1.5 m): one vehicle
    assert len(merge_moving_edges([real, edge], cam, 3.0, 30)) == 2
    out = merge_moving_edges([real, edge], cam, 3.0, 30, headway_frames=0.15 * 30)
    assert len(out) == 1
    # a follower 12 m behind at 10 m/s (0.75 s behind a 4.5 m car: close, but a car)
    follower = _lane_track(cam, y - 8.0, True, 50.0)
    assert len(merge_moving_edges([real, follower], cam, 3.0, 30, headway_frames=0.15 * 30)) == 2
