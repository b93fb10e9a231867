"""Failure modes of the scanline engine fixed on rendered scenes, on synthetic arrays."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from pipeline.engine import (
    EngineTrack,
    deduplicate,
    merge_inner_edges,
    runs_reaching,
    unmeasured_rebuilt,
)
from pipeline.preprocess import fill_rows, occluded_rows
from pipeline.strands import column_runs
from pipeline.trajectory import RawTrack, join_fragments

FPS = 30.0


def _track(sid: str, f0: int, rows: np.ndarray, u: np.ndarray, v: np.ndarray) -> EngineTrack:
    n = rows.size
    return EngineTrack(
        scanline_id=sid,
        frames=np.arange(f0, f0 + n, dtype=np.int64),
        s_px=rows.astype(np.float64),
        u=u.astype(np.float64),
        v=v.astype(np.float64),
        rear_s_px=np.full(n, np.nan),
        strength=float(n),
        exited=True,
        rows=rows.astype(np.float64),
    )


def test_occluder_rows_are_found_and_bridged() -> None:
    """A pole hiding 8 rows cuts every strand; the blind rows are filled from their sides."""
    rng = np.random.default_rng(1)
    L, T = 200, 600
    g = np.clip(110 + rng.normal(0, 2, (L, T)), 0, 255).astype(np.uint8)
    for k in range(8):  # vehicles crossing the whole scanline
        t0 = 20 + 70 * k
        for t in range(t0, min(T, t0 + 80)):
            front = int(3 * (t - t0))
            g[max(0, front - 25) : min(L, front + 1), t] = 40
    g[100:108] = np.clip(60 + rng.normal(0, 2, (8, T)), 0, 255).astype(np.uint8)  # the pole
    occ = occluded_rows(g, slice(0, T), 2, 10, 16)
    assert occ[100:108].all()
    # with its two half-hidden border rows on each side, nothing else
    assert occ[98:110].all() and occ.sum() == 12
    filled = fill_rows(g, occ)
    # a vehicle's strand now runs through the blind rows
    col = 20 + 70 * 3 + 40  # vehicle 3, front at row 120
    assert (filled[95:115, col] < 80).all()
    # an empty lane (no motion anywhere) or a wide static block is left alone
    quiet = np.clip(110 + rng.normal(0, 2, (L, T)), 0, 255).astype(np.uint8)
    assert not occluded_rows(quiet, slice(0, T), 2, 10, 16).any()
    wide = g.copy()
    wide[60:140] = 60
    assert not occluded_rows(wide, slice(0, T), 2, 10, 16)[60:140].any()


def test_fronts_in_rebuilt_rows_are_not_measurements() -> None:
    """Across a filled blind spot a front holds, then leaps: those samples are not measured."""
    rows = np.concatenate([np.arange(0.0, 100.0, 2.0), np.full(10, 108.0), np.arange(110.0, 190.0, 2.0)])
    t = replace(_track("A", 0, rows, rows, rows), det=np.ones(rows.size, dtype=bool))
    occ = np.zeros(200, dtype=bool)
    occ[100:109] = True
    out = unmeasured_rebuilt(t, [(0, 1000, occ)], 200)
    assert np.array_equal(out.det, ~occ[rows.astype(int)])
    assert not out.det[50:60].any() and out.det[:50].all() and out.det[60:].all()
    assert np.array_equal(out.rows, t.rows) and np.array_equal(out.s_px, t.s_px)
    # rows rebuilt only in another window, or nothing rebuilt: the track as it was
    assert unmeasured_rebuilt(t, [(1000, 2000, occ)], 200).det.all()
    assert unmeasured_rebuilt(t, [], 200) is t


def _traffic(L: int, T: int, seed: int) -> np.ndarray:
    """Eleven vehicles driving through a scanline of ``L`` rows at 5 rows/frame, 30 rows long."""
    rng = np.random.default_rng(seed)
    g = np.clip(110 + rng.normal(0, 2, (L, T)), 0, 255).astype(np.uint8)
    for k in range(11):
        t0 = 20 + 80 * k
        for t in range(t0, min(T, t0 + 90)):
            front = int(5 * (t - t0))
            g[max(0, front - 30) : min(L, front + 1), t] = 45
    return g


def test_a_wide_pole_with_people_passing_in_front_is_still_a_blind_spot() -> None:
    """20 hidden rows that keep a little motion (its edges, pedestrians) are filled too."""
    rng = np.random.default_rng(2)
    L, T = 400, 900
    g = _traffic(L, T, 2)
    g[170:190] = 55
    flick = rng.random((20, T)) < 0.006  # a pedestrian now and then
    g[170:190][flick] = 200
    occ = occluded_rows(g, slice(0, T), 2, 10, 24)
    assert occ[170:190].all() and not occ[:160].any() and not occ[200:].any()


def _raw(tid: int, f0: int, fronts: np.ndarray, *, late: bool = False, exited: bool = False) -> RawTrack:
    n = fronts.size
    return RawTrack(
        tid=tid,
        frames=np.arange(f0, f0 + n, dtype=np.int64),
        fronts=fronts.astype(np.float64),
        rears=np.full(n, np.nan),
        det=np.ones(n, dtype=bool),
        strength=float(n),
        exited=exited,
        start_born=False,
        open_end=False,
        late=late,
    )


def test_late_track_continues_the_lost_track_of_its_vehicle() -> None:
    """Lost at row 120 in clutter, found again at row 160 20 frames later: one vehicle."""
    lost = _raw(1, 0, np.linspace(0, 120, 60))
    late = _raw(2, 80, np.linspace(160, 399, 60), late=True, exited=True)
    other = _raw(3, 0, np.linspace(0, 399, 100), exited=True)  # exited: never a candidate
    out = join_fragments([lost, late, other], vmax=20.0, max_gap=300)
    assert sorted(r.tid for r in out) == [1, 3]
    joined = next(r for r in out if r.tid == 1)
    assert joined.exited and joined.frames[0] == 0 and joined.frames[-1] == 139
    assert np.all(np.diff(joined.frames) == 1) and np.all(np.diff(joined.fronts) >= 0)
    assert not joined.det[60:80].any()  # the bridged gap is not a measurement


def test_late_track_without_a_lost_predecessor_is_dropped() -> None:
    """A strand starting mid-scanline while the only upstream track is still seen."""
    alive = _raw(1, 0, np.full(300, 50.0))  # waiting, seen until frame 299
    late = _raw(2, 100, np.linspace(200, 399, 40), late=True, exited=True)
    out = join_fragments([alive, late], vmax=20.0, max_gap=300)
    assert [r.tid for r in out] == [1] and out[0].frames.size == 300


def test_runs_reaching_the_birth_zone() -> None:
    m = np.zeros((100, 50), dtype=np.uint8)
    m[5:60, 10:20] = 255  # strand from the entry
    m[70:90, 30:35] = 255  # blob crossing the scanline downstream
    col, st, _ = column_runs(m, min_len=2)
    up = runs_reaching(m, col, st, zone=30)
    assert up[(col >= 10) & (col < 20)].all() and not up[col >= 30].any()


def test_inner_edge_of_a_long_vehicle_is_not_a_second_vehicle() -> None:
    """A second front 0.3 s behind the first on the same strand is the same vehicle."""
    t = np.arange(120, dtype=np.float64)
    front = np.minimum(4.0 * t, 400.0)
    inner = np.clip(4.0 * (t - 9), 0.0, 400.0)  # 9 frames = 0.3 s behind
    follower = np.clip(4.0 * (t - 60), 0.0, 400.0)  # a real follower, 2 s behind
    z = np.zeros_like(t)
    a = _track("A", 0, front, z, z)
    b = _track("A", 0, inner, z, z)
    b.own_frac = 0.2  # measured inside the leader's run most of the time
    c = _track("A", 0, follower, z, z)
    c.own_frac = 0.2
    out = merge_inner_edges([a, b, c], 1.0 * FPS, 0.8, 0.7)
    assert [o.rows is a.rows or o.rows is c.rows for o in out] == [True, True]
    # a close follower seen on a strand of its own is a real vehicle
    b.own_frac = 1.0
    assert len(merge_inner_edges([a, b, c], 1.0 * FPS, 0.8, 0.7)) == 3


def test_side_by_side_platoon_is_not_deduplicated() -> None:
    """Two vehicles leaving a green side by side drift apart: both are kept; a rigid invader
    locked to its vehicle is dropped."""
    n = 150
    t = np.arange(n, dtype=np.float64)
    poly_a = np.array([[100.0, 0.0], [100.0, 1000.0]])
    poly_b = np.array([[160.0, 0.0], [160.0, 1000.0]])
    sa = 0.02 * t**2  # accelerates from the stop line
    sb = 0.03 * np.maximum(t - 15, 0) ** 2  # starts later, drifts by tens of pixels
    a = _track("A", 0, sa, np.full(n, 100.0), sa)
    b = _track("B", 0, sb, np.full(n, 160.0), sb)
    b.strength = 0.5 * a.strength
    polys = {"A": poly_a, "B": poly_b}
    # both fronts stay within the along/lateral tolerances: only rigidity tells them apart
    assert len(deduplicate([a, b], polys, 120.0, 120.0, 0.8, 1.0)) == 1
    out = deduplicate([a, b], polys, 120.0, 120.0, 0.8, 1.0, 15.0)
    assert len(out) == 2
    # the invader: the top of vehicle A seen on B, a constant offset from A's front
    inv = _track("B", 0, sa + 8, np.full(n, 160.0), sa + 8)
    inv.strength = 0.5 * a.strength
    out = deduplicate([a, inv], polys, 120.0, 120.0, 0.8, 1.0, 15.0)
    assert len(out) == 1 and out[0].scanline_id == "A"


def test_dark_vehicle_is_not_a_shadow() -> None:
    """A cast shadow (~0.6 of the pavement) is removed; a dark car body (~0.3) is kept."""
    from pipeline.config import EngineParams
    from pipeline.preprocess import remove_shadows

    p = EngineParams()
    rng = np.random.default_rng(3)
    g = np.clip(116 + rng.normal(0, 1, (60, 80)), 0, 255).astype(np.uint8)
    g[10:25, 20:40] = 70  # cast shadow
    g[35:50, 20:40] = 35  # dark vehicle body
    level = np.full(60, 116, dtype=np.int64)
    mean_max = p.shadow_mean_ratio * level.astype(np.float64)
    _, shadow = remove_shadows(g, level, mean_max, p.shadow_variance, p.shadow_floor_ratio)
    assert shadow[12:23, 22:38].all()
    assert not shadow[37:48, 22:38].any()


def test_a_waiting_head_that_leaves_at_speed_is_trimmed() -> None:
    """1 s at the entry, then 6 px/frame at once: the head was not this vehicle's front."""
    from pipeline.trajectory import _false_head

    y = np.r_[np.full(30, 1.0), 1.0 + 6.0 * np.arange(1, 61)]
    assert _false_head(y, FPS) == 29
    # a vehicle that waited and pulls away gradually keeps its wait
    t = np.arange(1, 91, dtype=np.float64)
    gradual = np.r_[np.full(30, 1.0), 1.0 + 0.02 * t**2]
    assert _false_head(gradual, FPS) == 0
    # one that never waited has no head
    assert _false_head(6.0 * np.arange(90, dtype=np.float64), FPS) == 0


def _creeping_entry_runs(creep: float, n: int = 200) -> tuple[np.ndarray, ...]:
    """One long vehicle creeping in through the first row at ``creep`` rows/frame from frame 30
    (its rear still before the scanline), then driving off at 3 rows/frame from frame 70."""
    cols, st, en = [], [], []
    for t in range(30, n):
        front = creep * (t - 30) if t < 70 else creep * 40 + 3.0 * (t - 70)
        if front >= 199:
            break
        cols.append(t)
        st.append(0)
        en.append(int(front))
    i64 = lambda x: np.asarray(x, dtype=np.int64)  # noqa: E731
    return i64(cols), i64(st), i64(en)


def test_new_track_is_traced_back_to_where_its_strand_came_in() -> None:
    """A strand starts a track only once it is ``min_vehicle_px`` long; a car creeping in at
    0.15 px/frame is that long a second after its front crossed the first point. The trace
    follows the strand's end back through the first rows, so the entry is on time."""
    from pipeline.config import EngineParams
    from pipeline.evaluate import Track, track_events
    from pipeline.trajectory import Tracker, keep_track, smooth_track

    def entry_s(trace_s: float) -> float | None:
        p = EngineParams(entry_trace_s=trace_s)
        tr = Tracker(200, FPS, p)
        runs = _creeping_entry_runs(0.15)
        tr.step_block(0, 200, *runs)
        kept = [r for r in tr.finish() if keep_track(r, 200, FPS, p)]
        assert len(kept) == 1
        tj = smooth_track(kept[0], 200, FPS)
        assert np.all(np.diff(tj.frames) == 1) and np.all(np.diff(tj.rows) >= 0)
        t = Track("a", "sl", tj.frames, tj.frames / FPS, tj.rows)
        return track_events(t, 199.0)[0]

    truth = 30 / FPS
    traced, untraced = entry_s(3.0), entry_s(0.0)
    assert traced is not None and abs(traced - truth) <= 0.1
    assert untraced is not None and untraced - truth > 0.5


def test_only_shadows_at_a_strand_end_are_dropped() -> None:
    """A cast shadow ahead of or behind a vehicle goes; a dark band inside its body stays."""
    from pipeline.strands import run_end_fringes, shadow_fringes

    L, T = 120, 40
    mask = np.zeros((L, T), np.uint8)
    mask[20:80] = 255  # one strand: rows 20-79 in every column
    shadow = np.zeros((L, T), bool)
    shadow[20:28] = True  # behind the vehicle (its rear end)
    shadow[45:50] = True  # a dark windscreen band between body rows
    shadow[70:80] = True  # ahead of it, reaching the strand's front
    shadow[100:105] = True  # outside every strand: irrelevant
    ends = run_end_fringes(mask > 0, shadow)
    assert ends[20:28].all() and ends[70:80].all()
    assert not ends[45:50].any() and not ends[100:105].any()
    # the whole rule: every shadow pixel of the strand goes unless only the ends may
    every = shadow_fringes(mask, shadow, 0.5)
    assert every[45:50].all() and every[70:80].all()
    only_ends = shadow_fringes(mask, shadow, 0.5, ends_only=True)
    assert only_ends[20:28].all() and only_ends[70:80].all()
    assert not only_ends[45:50].any()
    # a strand that is mostly shadow-like is a dark vehicle: nothing of it goes
    dark = np.zeros((L, T), bool)
    dark[22:78] = True
    assert not shadow_fringes(mask, dark, 0.5, ends_only=True)[20:80].any()
    # a shadow run touching the scanline's last row is at the strand's end too
    edge = np.zeros((L, T), np.uint8)
    edge[100:] = 255
    sh2 = np.zeros((L, T), bool)
    sh2[112:] = True
    assert run_end_fringes(edge > 0, sh2)[112:].all()


def test_head_is_extrapolated_at_a_constant_ground_speed() -> None:
    """A vehicle first seen past the entry of a perspective scanline (each row further on
    covers less road, as for a vehicle approaching the camera) reached the entry when its
    constant ground speed says, not when its speed in rows does."""
    from pipeline.trajectory import RawTrack, smooth_track

    L = 200
    rows_idx = np.arange(L, dtype=np.float64)
    ground = 60.0 * (1.0 - (1.0 - rows_idx / L) ** 2)  # metres; 0.6 m per row at row 0
    v = 0.3  # m/frame (9 m/s)
    f = np.arange(60, 140, dtype=np.int64)  # first seen 15 m in
    g = v * (f - 10)  # on the first point at frame 10
    rows = np.interp(g, ground, rows_idx)
    raw = RawTrack(tid=1, frames=f, fronts=rows, rears=rows - 10, det=np.ones(f.size, bool),
                   strength=1000.0, exited=False, start_born=False, open_end=True)
    on_ground = smooth_track(raw, L, FPS, ground)
    in_rows = smooth_track(raw, L, FPS)
    # the entry: the first frame at (or before) the first row
    assert int(on_ground.frames[0]) == 10
    assert abs(np.interp(on_ground.rows[0], rows_idx, ground)) < 0.31
    # the head in rows is the straight line at the nearer rows' pace: it arrives too late
    assert int(in_rows.frames[0]) >= 13
    assert not on_ground.det[: 60 - 10].any() and on_ground.det[60 - 10 :].all()


def _covered_entry_runs(L: int, T: int, starts: list[int]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A tall vehicle of the next lane drives in over the first rows and stands over rows
    0-60 from frame 50 on; vehicles of the lane come out from behind it, first seen whole
    (rows 70-100) and driving at 3 rows/frame."""
    m = np.zeros((L, T), np.uint8)
    for t in range(T):
        m[0 : min(61, 12 + t), t] = 255
    for f0 in starts:
        for t in range(f0, T):
            front = 100 + 3 * (t - f0)
            if front - 30 >= L:
                break
            m[max(0, front - 30) : min(L, front + 1), t] = 255
    return column_runs(m, min_len=2), m


def test_vehicles_coming_out_from_behind_a_standing_cover_are_kept() -> None:
    """Their strands join the cover's (a blob reaching the entry) and start late tracks with
    no lost track upstream to continue; they drive out, so they are vehicles, not fragments."""
    from pipeline.config import EngineParams
    from pipeline.trajectory import Tracker, keep_track

    L, T = 300, 900
    starts = [200, 350, 500, 650]
    (col, st, en), m = _covered_entry_runs(L, T, starts)

    def exits(cover_s: float) -> list[RawTrack]:
        p = EngineParams(covered_entry_s=cover_s)
        tr = Tracker(L, FPS, p)
        up = runs_reaching(m, col, st, tr.birth_zone)
        tr.step_block(0, T, col, st, en, None, up)
        return [r for r in tr.finish() if r.exited and keep_track(r, L, FPS, p)]

    def out_frames(tracks: list[RawTrack]) -> list[int]:
        return sorted(int(r.frames[-1]) for r in tracks)

    # each vehicle's front reaches the last rows (exit_margin_px) about 66 frames after it
    # is first seen; one track per vehicle, none late any more
    kept = exits(5.0)
    assert not any(r.late for r in kept)
    expected = [f0 + (L - 1 - 100) // 3 for f0 in starts]
    got = out_frames(kept)
    assert len(got) == len(starts)
    assert all(abs(a - b) <= 3 for a, b in zip(got, expected, strict=True))
    # the rule off: all of them dropped as fragments (no lost track upstream to continue)
    assert exits(0.0) == []


def test_only_a_covered_late_track_that_drives_out_in_view_is_kept() -> None:
    def late(**kw: object) -> RawTrack:
        r = _raw(2, 100, np.linspace(150, 399, 60), late=True, exited=True)
        return replace(r, **{"covered": True, **kw})  # type: ignore[arg-type]

    args = {"vmax": 20.0, "max_gap": 300, "min_cover_progress": 80.0, "min_cover_frames": 15}
    out = join_fragments([late()], **args)  # type: ignore[arg-type]
    assert [r.tid for r in out] == [2] and not out[0].late
    assert join_fragments([late(covered=False)], **args) == []  # type: ignore[arg-type]
    assert join_fragments([late(exited=False)], **args) == []  # type: ignore[arg-type]
    short = _raw(2, 100, np.linspace(340, 399, 60), late=True, exited=True)
    assert join_fragments([replace(short, covered=True)], **args) == []  # type: ignore[arg-type]
    blind = late()
    blind.det[::2] = False  # coasted half the time: not seen driving out
    assert join_fragments([blind], **args) == []  # type: ignore[arg-type]


def test_a_wide_pole_is_a_blind_spot_and_a_waiting_car_is_not() -> None:
    """40 motionless rows of 400: filled when they stay still while the traffic around them
    moves (a pole near the camera), not when they move with it (a car of a waiting queue)."""
    L, T = 400, 900
    g = _traffic(L, T, 3)
    pole = g.copy()
    pole[170:210] = 55
    kw = {"wide_rows": 40, "chunk_cols": 60}
    occ = occluded_rows(pole, slice(0, T), 2, 10, 24, **kw)  # type: ignore[arg-type]
    assert occ[170:210].all() and not occ[:160].any() and not occ[220:].any()
    assert not occluded_rows(pole, slice(0, T), 2, 10, 24)[170:210].any()  # not without it
    queue = g.copy()
    queue[170:210] = 55  # a waiting car ...
    for t0 in (300, 700):  # ... whose rows move each time the queue leaves and refills
        for t in range(t0, t0 + 60):
            queue[170:210, t] = 55 if (t // 4) % 2 else 140
    assert not occluded_rows(queue, slice(0, T), 2, 10, 24, **kw)[170:210].any()  # type: ignore[arg-type]


def test_an_end_hidden_behind_a_pole_is_found_and_a_waiting_queue_is_not() -> None:
    """The warning for a scanline whose last (or first) pixels never show the traffic."""
    from pipeline.preprocess import hidden_ends, still_rows

    L, T = 400, 900
    kw = {"dt": 2, "thrld": 10, "chunk_cols": 60}
    pole = _traffic(L, T, 4)
    pole[350:395] = 70  # a pole along the last part; the last 5 rows show the road again
    still, moving = still_rows(pole, slice(0, T), **kw)
    assert moving >= 10
    assert hidden_ends(still, moving, min_rows=12, slack=20) == (0, 45)
    # a pole in the middle is a blind spot for the fill, not a hidden end
    mid = _traffic(L, T, 5)
    mid[200:245] = 70
    assert hidden_ends(*still_rows(mid, slice(0, T), **kw), min_rows=12, slack=20) == (0, 0)
    # a queue waiting over the first 60 rows moves each time it leaves and refills
    queue = _traffic(L, T, 6)
    queue[0:60] = 50
    for t0 in (300, 700):
        for t in range(t0, t0 + 60):
            queue[0:60, t] = 50 if (t // 4) % 2 else 140
    assert hidden_ends(*still_rows(queue, slice(0, T), **kw), min_rows=12, slack=20) == (0, 0)
    # no traffic at all: nothing to compare with
    quiet = np.full((L, T), 110, np.uint8)
    assert hidden_ends(*still_rows(quiet, slice(0, T), **kw), min_rows=12, slack=20) == (0, 0)


def test_hidden_end_warnings_say_which_end_and_how_much() -> None:
    from jobs.process import scanline_warnings

    w = scanline_warnings({"a": 0.9, "b": 0.8}, {}, {"a": (0, 42), "b": (12, 0)}, {"a": 195, "b": 130})
    assert [(x["scanline_id"], x["code"]) for x in w] == [("a", "hidden_exit"), ("b", "hidden_entry")]
    assert "42 px next to its last point (22 % of it)" in w[0]["message"]
    assert "end it before it" in w[0]["message"] and "start it after it" in w[1]["message"]
    assert scanline_warnings({"a": 0.9}, {}, {"a": (0, 0)}, {"a": 100}) == []


def test_a_track_that_left_through_a_hidden_exit_gets_its_tail() -> None:
    """Exited 40 rows before the last one (a pole over the exit): on at its last speed."""
    from pipeline.trajectory import smooth_track

    L = 200
    raw = _raw(1, 100, np.linspace(0, 159, 54), exited=True)  # 3 rows/frame
    tj = smooth_track(raw, L, FPS)
    assert tj.rows[-1] == L - 1 and tj.frames[-1] == 153 + 14  # 40 rows at 3 rows/frame
    assert np.all(np.diff(tj.frames) == 1) and np.all(np.diff(tj.rows) >= 0)
    assert not tj.det[54:].any() and tj.det[:54].all()
    # the video ends 5 frames after: the tail stops there, short of the last point
    cut = smooth_track(raw, L, FPS, last_frame=158)
    assert cut.frames[-1] == 158 and cut.rows[-1] < L - 1
    # an ordinary exit, a few rows before the end, still just closes at the last row
    near = smooth_track(_raw(2, 0, np.linspace(0, 196, 50), exited=True), L, FPS)
    assert near.frames[-1] == 49 and near.rows[-1] == L - 1
