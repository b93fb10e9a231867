"""Evaluation metrics on hand-made cases and through the CLI."""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

import numpy as np
import pytest

from pipeline.evaluate import Event, Track, count_accuracy, evaluate, match_times, track_events

FPS = 10.0
L = 200.0


def _track(
    tid: str, t0: float, speed: float, sid: str = "A", t_end: float = 60.0, shift_px: float = 0.0
) -> Track:
    """A vehicle entering at t0 and moving at constant speed (px/s), clipped to [0, L]."""
    frames = np.arange(round(t0 * FPS) - 5, round(t_end * FPS))
    frames = frames[frames >= 0]
    t = frames / FPS
    s = (t - t0) * speed + shift_px
    keep = (s >= 0) & (s <= L)
    return Track(tid, sid, frames[keep], t[keep], s[keep], s[keep] - 1.0)


def _truth(n: int = 6) -> tuple[list[Track], list[Event]]:
    tracks = [_track(f"v{i}", 2.0 + 5.0 * i, 50.0 + 3 * i) for i in range(n)]
    events = []
    for i, tr in enumerate(tracks):
        t0 = 2.0 + 5.0 * i
        events.append(Event(tr.id, "A", "entry", t0))
        events.append(Event(tr.id, "A", "exit", t0 + L / (50.0 + 3 * i)))
    return tracks, events


def _relabel(tracks: list[Track], prefix: str = "d") -> list[Track]:
    return [
        Track(f"{prefix}{k}", t.scanline_id, t.frame, t.time_s, t.s_px)
        for k, t in enumerate(tracks)
    ]


def test_count_accuracy_formula() -> None:
    assert count_accuracy(55, 55) == 1.0
    assert count_accuracy(132, 120) == pytest.approx(0.9)
    assert count_accuracy(148, 115) == pytest.approx(1 - 33 / 115)
    assert count_accuracy(0, 0) == 1.0 and count_accuracy(3, 0) == 0.0


def test_perfect_detection() -> None:
    truth, ev = _truth()
    rep = evaluate(truth, ev, _relabel(truth), {"A": L})
    tot = rep["total"]
    assert tot["count_accuracy"] == 1.0
    assert tot["time_accuracy"] == 1.0 and tot["time_accuracy_mean"] == 1.0
    assert tot["matched_tracks"] == 6
    assert tot["position_error_median_px"] == 0.0
    assert tot["position_error_ground_median_px"] == pytest.approx(1.0)


def test_missed_vehicle() -> None:
    truth, ev = _truth()
    rep = evaluate(truth, ev, _relabel(truth[:5]), {"A": L})["total"]
    assert rep["detected_count"] == 5 and rep["count_accuracy"] == pytest.approx(5 / 6)
    assert rep["time_accuracy"] == pytest.approx(10 / 12)
    assert rep["track_recall"] == pytest.approx(5 / 6)


def test_extra_track_counts_but_does_not_match() -> None:
    truth, ev = _truth()
    extra = _track("ghost", 40.0, 80.0)
    rep = evaluate(truth, ev, [*_relabel(truth), extra], {"A": L})["total"]
    assert rep["detected_count"] == 7 and rep["count_accuracy"] == pytest.approx(5 / 6)
    assert rep["time_accuracy"] == 1.0  # truth events all found
    assert rep["event_precision"] == pytest.approx(12 / 14)
    assert rep["matched_tracks"] == 6


def test_split_track_is_an_overcount() -> None:
    truth, ev = _truth(1)
    t = truth[0]
    half = t.frame.size // 2
    parts = [
        Track("a", "A", t.frame[:half], t.time_s[:half], t.s_px[:half]),
        Track("b", "A", t.frame[half:], t.time_s[half:], t.s_px[half:]),
    ]
    rep = evaluate(truth, ev, parts, {"A": L})["total"]
    assert rep["detected_count"] == 2 and rep["count_accuracy"] == 0.0
    assert rep["time_accuracy"] == 1.0  # entry from part a, exit from part b


@pytest.mark.parametrize(("dt", "matched"), [(0.3, True), (0.49, True), (0.8, False)])
def test_time_shift_against_tolerance(dt: float, matched: bool) -> None:
    truth, ev = _truth(3)
    shifted = [_track(f"d{i}", 2.0 + 5.0 * i + dt, 50.0 + 3 * i) for i in range(3)]
    rep = evaluate(truth, ev, shifted, {"A": L}, gate_px=100.0)["total"]
    assert rep["time_accuracy"] == (1.0 if matched else 0.0)
    # the position error of a time shift is speed * dt
    assert rep["position_error_median_px"] == pytest.approx(dt * 53.0, rel=0.1)


def test_position_shift() -> None:
    truth, ev = _truth(4)
    det = [_track(f"d{i}", 2.0 + 5.0 * i, 50.0 + 3 * i, shift_px=4.0) for i in range(4)]
    rep = evaluate(truth, ev, det, {"A": L})["total"]
    assert rep["position_error_median_px"] == pytest.approx(4.0, abs=0.01)
    assert rep["matched_tracks"] == 4
    far = [_track(f"d{i}", 2.0 + 5.0 * i, 50.0 + 3 * i, shift_px=60.0) for i in range(4)]
    assert evaluate(truth, ev, far, {"A": L})["total"]["matched_tracks"] == 0


def test_lost_events_say_why() -> None:
    """Each unmatched truth event gets its cause: no track, track lacks it, early or late."""
    truth, ev = _truth(4)
    inside = truth[1].s_px > 60  # starts 60 px inside the scanline (no entry), otherwise exact
    det = [
        truth[0],  # perfect
        Track("late_start", "A", truth[1].frame[inside], truth[1].time_s[inside], truth[1].s_px[inside]),
        _track("slow", 2.0 + 5.0 * 2 + 1.0, 52.0 + 3 * 2),  # 1 s late everywhere
    ]  # vehicle v3: not detected at all
    rep = evaluate(truth, ev, _relabel(det), {"A": L}, gate_px=100.0)
    out = {(e["vehicle_id"], e["kind"]): e for e in rep["events"]}
    assert len(rep["events"]) == 8
    assert out[("v0", "entry")]["outcome"] == out[("v0", "exit")]["outcome"] == "matched"
    assert out[("v1", "entry")]["outcome"] == "track_lacks_event"
    assert out[("v1", "exit")]["outcome"] == "matched"
    assert out[("v2", "entry")]["outcome"] == "off_late"
    assert out[("v2", "entry")]["error_s"] == pytest.approx(1.0, abs=0.15)
    assert out[("v3", "entry")]["outcome"] == out[("v3", "exit")]["outcome"] == "no_track"
    lost = rep["total"]["lost_events"]
    assert lost == {"no_track": 2, "track_lacks_event": 1, "off_early": 0, "off_late": 2}
    assert sum(lost.values()) == rep["total"]["truth_events"] - rep["total"]["matched_events"]


def test_one_to_one_event_matching() -> None:
    # two detections near one truth event: only one matches
    assert len(match_times([10.0], [10.1, 10.2], 0.5)) == 1
    # the assignment maximises matches: a greedy nearest choice would lose one
    m = match_times([10.0, 10.6], [10.3, 11.0], 0.5)
    assert len(m) == 2


def test_track_events_interpolate_and_edges() -> None:
    t = np.array([1.0, 1.1, 1.2, 1.3])
    tr = Track("x", "A", np.arange(4), t, np.array([-10.0, 10.0, 30.0, 50.0]))
    en, ex = track_events(tr, 40.0)
    assert en == pytest.approx(1.05) and ex == pytest.approx(1.25)
    inside = Track("y", "A", np.arange(4), t, np.array([60.0, 80.0, 100.0, 120.0]))
    assert track_events(inside, 200.0) == (None, None)
    # starts 3 px inside at 100 px/s: extrapolated 0.03 s back
    near = Track("z", "A", np.arange(4), t, np.array([3.0, 13.0, 23.0, 33.0]))
    assert track_events(near, 200.0)[0] == pytest.approx(0.97)


def test_scanlines_are_separate() -> None:
    truth, ev = _truth(2)
    wrong = [Track(f"d{k}", "B", t.frame, t.time_s, t.s_px) for k, t in enumerate(truth)]
    rep = evaluate(truth, ev, wrong, {"A": L, "B": L})
    by = {r["scanline_id"]: r for r in rep["scanlines"]}
    assert by["A"]["detected_count"] == 0 and by["B"]["detected_count"] == 2
    assert by["B"]["count_accuracy"] == 0.0 and rep["total"]["time_accuracy"] == 0.0


# --- CLI ----------------------------------------------------------------------------------


def _parser() -> argparse.ArgumentParser:
    from simt.commands import evaluate as ev_cmd
    from simt.commands import process as process_cmd
    from simt.commands import synth as synth_cmd

    p = argparse.ArgumentParser()
    sub = p.add_subparsers(dest="command", required=True)
    synth_cmd.register(sub)
    ev_cmd.register(sub)
    process_cmd.register(sub)
    return p


def _run(argv: list[str]) -> int:
    args = _parser().parse_args(argv)
    return int(args.handler(args))


@pytest.fixture(scope="module")
def gt(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("gt")
    assert (
        _run(
            [
                "synth",
                str(out),
                "--seed",
                "2",
                "--seconds",
                "6",
                "--size",
                "320x180",
                "--fps",
                "15",
                "--quiet",
            ]
        )
        == 0
    )
    return out


def test_synth_cli_writes_everything(gt: Path) -> None:
    import av

    for name in (
        "video.mp4",
        "scanlines.json",
        "truth.csv",
        "truth_events.csv",
        "camera.json",
        "scene.json",
    ):
        assert (gt / name).is_file(), name
    with av.open(str(gt / "video.mp4")) as c:
        st = c.streams.video[0]
        assert st.codec_context.name == "h264" and st.codec_context.pix_fmt == "yuv420p"
        n = sum(1 for _ in c.decode(video=0))
    assert n == 90
    scene = json.loads((gt / "scene.json").read_text())
    assert scene["seed"] == 2 and scene["size"] == [320, 180] and scene["frames"] == 90
    assert {"lanes", "signal_plan", "vehicles"} <= set(scene)
    with (gt / "truth.csv").open() as fh:
        header = next(csv.reader(fh))
    assert header == [
        "vehicle_id",
        "scanline_id",
        "frame",
        "time_s",
        "s_px",
        "s_px_ground",
        "u",
        "v",
        "x",
        "y",
    ]
    with (gt / "truth_events.csv").open() as fh:
        assert next(csv.reader(fh)) == ["vehicle_id", "scanline_id", "entry_time_s", "exit_time_s"]


def _write_traj(
    path: Path, rows: list[dict[str, str]], drop: set[str] = frozenset(), dt: float = 0.0
) -> None:  # type: ignore[assignment]
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["track_id", "scanline_id", "frame", "time_s", "s_px", "u", "v"])
        for r in rows:
            if r["vehicle_id"] in drop:
                continue
            w.writerow(
                [
                    f"t{r['vehicle_id']}",
                    r["scanline_id"],
                    r["frame"],
                    float(r["time_s"]) + dt,
                    r["s_px"],
                    r["u"],
                    r["v"],
                ]
            )


def test_evaluate_cli_perfect_and_missing(
    gt: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with (gt / "truth.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert rows
    perfect = tmp_path / "perfect.csv"
    _write_traj(perfect, rows)
    out = tmp_path / "rep.json"
    assert (
        _run(["evaluate", "--truth", str(gt), "--trajectories", str(perfect), "--out", str(out)])
        == 0
    )
    rep = json.loads(out.read_text())
    assert rep["total"]["count_accuracy"] == 1.0
    assert rep["total"]["time_accuracy"] in (None, 1.0)
    assert rep["total"]["position_error_median_px"] == 0.0
    assert "TOTAL" in capsys.readouterr().out
    # dropping a vehicle lowers the count accuracy; truth.csv as GT works too
    gone = rows[0]["vehicle_id"]
    missing = tmp_path / "missing.csv"
    _write_traj(missing, rows, drop={gone})
    assert (
        _run(
            [
                "evaluate",
                "--truth",
                str(gt / "truth.csv"),
                "--trajectories",
                str(missing),
                "--out",
                str(out),
            ]
        )
        == 0
    )
    rep = json.loads(out.read_text())
    assert rep["total"]["detected_count"] == rep["total"]["truth_count"] - 1
    # EVENTS.csv: a missing vehicle's events have no track
    with (gt / "truth_events.csv").open() as fh:
        gone = next(r["vehicle_id"] for r in csv.DictReader(fh) if r["entry_time_s"])
    _write_traj(missing, rows, drop={gone})
    events = tmp_path / "events.csv"
    argv = ["evaluate", "--truth", str(gt), "--trajectories", str(missing), "--events", str(events)]
    assert _run(argv) == 0
    with events.open() as fh:
        ev_rows = list(csv.DictReader(fh))
    assert list(ev_rows[0]) == [
        "scanline_id", "vehicle_id", "kind", "truth_time_s", "detected_time_s", "error_s",
        "track_id", "outcome",
    ]  # fmt: skip
    gone_rows = [r for r in ev_rows if r["vehicle_id"] == gone]
    assert gone_rows and {r["outcome"] for r in gone_rows} == {"no_track"}
    assert {r["outcome"] for r in ev_rows if r["vehicle_id"] != gone} <= {"matched"}
    assert "events not matched: no track" in capsys.readouterr().out


def test_evaluate_cli_bad_input(
    gt: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "bad.csv"
    bad.write_text("track_id,frame\n1,2\n")
    assert _run(["evaluate", "--truth", str(gt), "--trajectories", str(bad)]) == 2
    assert "lacks column" in capsys.readouterr().err
    assert _run(["evaluate", "--truth", str(tmp_path), "--trajectories", str(bad)]) == 2
    assert _run(["evaluate", "--truth", str(gt), "--trajectories", str(tmp_path / "nope.csv")]) == 2


def test_synth_cli_bad_size() -> None:
    with pytest.raises(SystemExit) as exc:
        _parser().parse_args(["synth", "/tmp/x", "--size", "641x360"])
    assert exc.value.code == 2
    assert (
        _run(
            ["synth", "/dev/null/x", "--seconds", "1", "--size", "320x180", "--no-video", "--quiet"]
        )
        == 2
    )


def test_picture_stride() -> None:
    from simt.commands.evaluate import _picture_stride

    assert _picture_stride(2700, 2700) == 1.0
    assert _picture_stride(20001, 5001) == 4.0  # columns at frames 0, 4, ..., 20000
    assert _picture_stride(1000, 300) == pytest.approx(1000 / 300)  # not a power of two


def test_render_evaluation_marks_truth_and_events() -> None:
    from pipeline.render import LEGEND_MIN_WIDTH, OUTCOME_COLOURS, render_evaluation

    pic = np.full((50, 200, 3), 90, dtype=np.uint8)
    frames = np.arange(0.0, 200.0)
    rows = np.clip(frames * 0.25, 0, 49)
    out = render_evaluation(
        pic, 2.0, [(frames, rows)], [("entry", 40.0, "no_track"), ("exit", 300.0, "matched")]
    )
    assert out.shape == (50 + 44, LEGEND_MIN_WIDTH, 3)
    # the truth front (frame f: column f/2, row f/4) is drawn white, the rest is untouched
    assert (out[24, 48] > 200).all() and (out[5, 48] == 90).all()
    # the lost entry at frame 40 (column 20) on the first row, the matched exit (column 150)
    # on the last, each in its outcome's colour; the input is left alone
    assert tuple(int(c) for c in out[0, 20]) == OUTCOME_COLOURS["no_track"]
    assert tuple(int(c) for c in out[49, 150]) == OUTCOME_COLOURS["matched"]
    assert (pic == 90).all()


def test_evaluate_cli_pictures(gt: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import cv2

    from pipeline.render import OUTCOME_COLOURS

    run_dir = tmp_path / "run"
    argv = ["process", str(gt / "video.mp4"), "--scanlines", str(gt / "scanlines.json")]
    assert _run([*argv, "--out", str(run_dir), "--quiet"]) == 0
    pics = tmp_path / "pics"
    events = tmp_path / "events.csv"
    traj = str(run_dir / "trajectories.csv")
    argv = ["evaluate", "--truth", str(gt), "--trajectories", traj]
    assert _run([*argv, "--pictures", str(pics), "--events", str(events)]) == 0
    assert "pictures:" in capsys.readouterr().out
    ids = [s["id"] for s in json.loads((gt / "scanlines.json").read_text())["scanlines"]]
    fps = json.loads((run_dir / "summary.json").read_text())["fps"]
    with events.open() as fh:
        ev_rows = list(csv.DictReader(fh))
    checked = 0
    for sid in ids:
        src = cv2.imread(str(run_dir / "stmaps" / f"{sid}.png"))
        out = cv2.imread(str(pics / f"{sid}.png"))
        assert out is not None and out.shape[0] == src.shape[0] + 44
        # every truth event of the scanline has its marker on the first or last row (unless
        # another marker of the same row is drawn over it)
        mine = [r for r in ev_rows if r["scanline_id"] == sid]
        for r in mine:
            x = round(float(r["truth_time_s"]) * fps)  # stride 1 on a 6 s clip
            others = [round(float(o["truth_time_s"]) * fps) for o in mine
                      if o is not r and o["kind"] == r["kind"]]  # fmt: skip
            if any(abs(x - o) <= 12 for o in others):
                continue
            y = 0 if r["kind"] == "entry" else src.shape[0] - 1
            px = tuple(int(c) for c in out[y, min(x, src.shape[1] - 1)])
            assert max(abs(a - b) for a, b in zip(px, OUTCOME_COLOURS[r["outcome"]], strict=True)) <= 2
            checked += 1
    assert checked >= 3
    # without STmap pictures: a clear error, exit 2
    bare = tmp_path / "bare"
    assert _run(["process", str(gt / "video.mp4"), "--scanlines", str(gt / "scanlines.json"),
                 "--out", str(bare), "--quiet", "--no-stmaps"]) == 0  # fmt: skip
    argv = ["evaluate", "--truth", str(gt), "--trajectories", str(bare / "trajectories.csv")]
    assert _run([*argv, "--pictures", str(tmp_path / "p2")]) == 2
    assert "no STmap pictures" in capsys.readouterr().err


def test_process_with_calibration_reports_the_ground_resolution(gt: Path, tmp_path: Path) -> None:
    from jobs.process import _parse_calibration
    from pipeline.engine import _ground_arclength
    from pipeline.scanline import parse_scanlines

    run_dir = tmp_path / "cal"
    argv = ["process", str(gt / "video.mp4"), "--scanlines", str(gt / "scanlines.json"),
            "--calibration", str(gt / "camera.json"), "--out", str(run_dir), "--quiet",
            "--no-stmaps"]  # fmt: skip
    assert _run(argv) == 0
    summary = json.loads((run_dir / "summary.json").read_text())
    cam = _parse_calibration(json.loads((gt / "camera.json").read_text()))
    sls = {s.id: s for s in parse_scanlines(json.loads((gt / "scanlines.json").read_text()))}
    for s in summary["scanlines"]:
        g = _ground_arclength(cam, sls[s["id"]].pixels())
        assert g is not None
        step = np.diff(g)
        assert s["entry_m_per_px"] == pytest.approx(float(np.median(step[:5])), abs=1e-4)
        assert s["exit_m_per_px"] == pytest.approx(float(np.median(step[-5:])), abs=1e-4)
    # a warning for exactly the scanlines whose first point is coarse
    coarse = {w["scanline_id"] for w in summary["warnings"] if w["code"] == "coarse_entry"}
    assert coarse == {s["id"] for s in summary["scanlines"] if s["entry_m_per_px"] >= 0.3}
    # uncalibrated: no such keys, and nothing to say about the resolution
    plain = tmp_path / "plain"
    assert _run([*argv[:4], "--out", str(plain), "--quiet", "--no-stmaps"]) == 0
    plain_summary = json.loads((plain / "summary.json").read_text())
    assert all("entry_m_per_px" not in s for s in plain_summary["scanlines"])
    assert all(w["code"] != "coarse_entry" for w in plain_summary["warnings"])
    assert all(w["code"] != "against_traffic" for w in plain_summary["warnings"])
    # every scanline reversed: most are flagged as drawn against the traffic
    scan = json.loads((gt / "scanlines.json").read_text())
    for sl in scan["scanlines"]:
        sl["points"] = sl["points"][::-1]
    (tmp_path / "reversed.json").write_text(json.dumps(scan))
    rev = tmp_path / "rev"
    assert _run([*argv[:2], "--scanlines", str(tmp_path / "reversed.json"), "--out", str(rev),
                 "--quiet", "--no-stmaps"]) == 0  # fmt: skip
    flagged = {w["scanline_id"] for w in json.loads((rev / "summary.json").read_text())["warnings"]
               if w["code"] == "against_traffic"}  # fmt: skip
    assert len(flagged) >= len(scan["scanlines"]) / 2


def test_vehicles_csv_events_score_as_simt_evaluate(gt: Path, tmp_path: Path) -> None:
    """vehicles.csv: one row per track; its entry/exit times are the events `simt evaluate`
    scores, so matching them against the truth gives the same time accuracy."""
    run_dir = tmp_path / "veh"
    argv = ["process", str(gt / "video.mp4"), "--scanlines", str(gt / "scanlines.json"),
            "--calibration", str(gt / "camera.json"), "--out", str(run_dir), "--quiet",
            "--no-stmaps"]  # fmt: skip
    assert _run(argv) == 0
    traj = list(csv.DictReader((run_dir / "trajectories.csv").open()))
    veh = list(csv.DictReader((run_dir / "vehicles.csv").open()))
    assert [v["track_id"] for v in veh] == list(dict.fromkeys(r["track_id"] for r in traj))
    assert {"distance_m", "mean_speed_mps", "max_speed_mps"} <= set(veh[0])
    by_id: dict[str, list[dict[str, str]]] = {}
    for r in traj:
        by_id.setdefault(r["track_id"], []).append(r)
    for v in veh:
        rows = by_id[v["track_id"]]
        assert int(v["first_frame"]) == int(rows[0]["frame"])
        assert int(v["last_frame"]) == int(rows[-1]["frame"])
        if v["entry_time_s"] and v["exit_time_s"]:
            assert float(v["travel_time_s"]) == pytest.approx(
                float(v["exit_time_s"]) - float(v["entry_time_s"]), abs=2e-3)
        speeds = [float(r["speed_mps"]) for r in rows if r["speed_mps"]]
        if speeds:
            assert float(v["max_speed_mps"]) == pytest.approx(max(speeds), abs=2e-3)
    report = tmp_path / "report.json"
    assert _run(["evaluate", "--truth", str(gt), "--trajectories",
                 str(run_dir / "trajectories.csv"), "--out", str(report)]) == 0  # fmt: skip
    total = json.loads(report.read_text())["total"]
    truth = list(csv.DictReader((gt / "truth_events.csv").open()))
    matched = events = 0
    for sid in {r["scanline_id"] for r in truth}:
        for kind in ("entry", "exit"):
            tru = [float(r[f"{kind}_time_s"]) for r in truth
                   if r["scanline_id"] == sid and r[f"{kind}_time_s"]]  # fmt: skip
            det = [float(v[f"{kind}_time_s"]) for v in veh
                   if v["scanline_id"] == sid and v[f"{kind}_time_s"]]  # fmt: skip
            matched += len(match_times(tru, det, 0.5))
            events += len(tru)
    assert events == total["truth_events"] > 0
    assert matched == total["matched_events"] > 0
