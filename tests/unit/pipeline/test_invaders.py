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


def _pair(along: float, drift: float = 0.0, stand: int = 0) -> tuple[EngineTrack, EngineTrack]:
    """A real front on lane A and the body it draws on lane B, ``along`` px further along."""
    n = 120
    s = np.concatenate([np.linspace(0.0, 600.0, n - stand), np.full(stand, 600.0)])
    a = _track("A", s, np.column_stack([np.full(n, 100.0), s]), 100.0)
    off = along + drift * np.linspace(-1.0, 1.0, n)
    b = _track("B", s + off, np.column_stack([np.full(n, 150.0), s + off]), 50.0)
    return a, b


POLYS = {"A": np.array([[100.0, 0.0], [100.0, 1000.0]]), "B": np.array([[150.0, 0.0], [150.0, 1000.0]])}


def _always(weak: EngineTrack, strong: EngineTrack, frames: np.ndarray) -> float | None:
    return 1.0


#: strand lengths: lane A's vehicle 10 m, the sliver of it over lane B 3 m, lane C's own 9 m
LENGTHS = {"A": 10.0, "B": 3.0, "C": 9.0}


def _extent(t: EngineTrack) -> float | None:
    return LENGTHS[t.scanline_id]


def test_loose_pass_drops_a_tall_body_locked_further_along() -> None:
    """Locked 90 px along (beyond along_px 60): the second pass needs the body test and a
    rigid offset, and motion."""

    def dedup(tracks: list[EngineTrack], **kw: object) -> list[str]:
        kw.setdefault("extent", _extent)
        out = deduplicate(tracks, POLYS, 60.0, 120.0, 0.8, 1.0, 15.0, **kw)  # type: ignore[arg-type]
        return sorted(t.scanline_id for t in out)

    a, b = _pair(90.0)
    assert dedup([a, b], body=_always) == ["A", "B"]  # one pass: too far along
    assert dedup([a, b], body=_always, loose_along_px=120.0) == ["A"]
    # the second pass is for calibrated cameras only: pixels alone keep both
    assert dedup([a, b], loose_along_px=120.0) == ["A", "B"]
    # the body test says no: kept
    assert dedup([a, b], body=lambda w, s, f: 0.2, loose_along_px=120.0) == ["A", "B"]
    # two vehicles drifting apart side by side are not one rigid body, even through the box
    a, b = _pair(90.0, drift=40.0)
    assert dedup([a, b], body=_always, loose_along_px=120.0) == ["A", "B"]
    # ...nor two that mostly stand side by side in a queue
    a, b = _pair(90.0, stand=80)
    assert dedup([a, b], body=_always, loose_along_px=120.0) == ["A", "B"]
    # a strand as long as the other's is a vehicle of its own, driving beside it
    a, b = _pair(90.0)
    assert dedup([a, b], body=_always, loose_along_px=120.0, extent=lambda t: 9.0) == ["A", "B"]
    # lengths unknown (no rear measured): nothing is dropped in the second pass
    assert dedup([a, b], body=_always, loose_along_px=120.0, extent=lambda t: None) == ["A", "B"]


def test_loose_pass_keeps_a_vehicle_whose_partner_is_itself_an_invader() -> None:
    """Lane A's vehicle draws a strong strand on lane B (locked strictly); lane C's own vehicle
    is locked loosely to that strand (a short one, as if it were a sliver of it). The strand's
    body box stands at a false front, so it takes nothing with it."""
    n = 120
    s = np.linspace(0.0, 600.0, n)
    a = _track("A", s, np.column_stack([np.full(n, 100.0), s]), 60.0)
    b = _track("B", s + 5, np.column_stack([np.full(n, 150.0), s + 5]), 200.0)
    c = _track("C", s + 95, np.column_stack([np.full(n, 200.0), s + 95]), 80.0)
    polys = {**POLYS, "C": np.array([[200.0, 0.0], [200.0, 1000.0]])}
    # the body test: B's strand fails in A's box (the stronger one is asked about: no), C's
    # front looks through the box placed at B's front
    def body(weak: EngineTrack, strong: EngineTrack, frames: np.ndarray) -> float | None:
        return 1.0 if (weak.scanline_id, strong.scanline_id) == ("C", "B") else 0.0

    def farther(x: EngineTrack, y: EngineTrack, frames: np.ndarray) -> int | None:
        rank = {"A": 0, "B": 1, "C": 2}  # A nearest the camera
        return 0 if rank[x.scanline_id] > rank[y.scanline_id] else 1

    kw = {"body": body, "loose_along_px": 120.0, "extent": lambda t: {"A": 10.0, "B": 10.0, "C": 3.0}[t.scanline_id]}
    out = deduplicate([a, b, c], polys, 60.0, 120.0, 0.8, 1.0, 15.0, **kw)  # type: ignore[arg-type]
    assert sorted(t.scanline_id for t in out) == ["A", "B"]  # without the camera's geometry
    out = deduplicate([a, b, c], polys, 60.0, 120.0, 0.8, 1.0, 15.0, farther=farther, **kw)  # type: ignore[arg-type]
    assert sorted(t.scanline_id for t in out) == ["A", "B", "C"]


def test_farther_test_knows_which_lane_lies_beyond() -> None:
    from pipeline.engine import _farther_test

    cam = _camera()  # above x = 0, 20 m south of the origin, looking north
    # lanes 8 and 11.5 m east of the camera's line of sight: the second one lies beyond
    y = np.linspace(10.0, 30.0, 60)

    def lane(x: float) -> np.ndarray:
        return np.rint(_pixels(cam, np.column_stack([np.full(60, x), y, np.zeros(60)]))).astype(np.int64)

    lanes = {"A": lane(8.0), "B": lane(11.5)}
    test = _farther_test(cam, lanes)
    ya = np.linspace(12.0, 25.0, 40)
    near = _track("A", ya, _pixels(cam, np.column_stack([np.full(40, 8.0), ya, np.zeros(40)])), 1.0)
    # the roof of the same vehicle, seen on lane B's scanline, and located on its ground
    far = _track("B", ya, _pixels(cam, np.column_stack([np.full(40, 11.5), ya + 1.5, np.zeros(40)])), 1.0)
    fr = np.arange(40, dtype=np.int64)
    assert test(near, far, fr) == 1 and test(far, near, fr) == 0
    # two fronts on one line seen from the camera: neither lies beyond
    same = _track("B", ya, np.column_stack([near.u, near.v]), 1.0)
    assert test(near, same, fr) is None


def test_strand_extent_is_measured_on_the_ground() -> None:
    from pipeline.engine import _extent_test

    rows = np.linspace(100.0, 200.0, 20)
    t = _track("A", rows, np.column_stack([rows, rows]), 1.0)
    t.rear_s_px = rows - 40.0  # 40 px long
    ext = _extent_test({"A": np.arange(400, dtype=np.float64) * 0.25, "B": None})
    assert ext(t) == 10.0  # 0.25 m per row
    t.rear_s_px[:17] = np.nan  # rears seen in 3 frames only: unknown
    assert ext(t) is None
    t.scanline_id = "B"  # a scanline with no ground map
    assert ext(t) is None
