"""Accuracy of the scanline engine on generated scenarios from held-out seeds (issue 3 targets).

For each seed: ``simt synth`` (90 s, 1280x720, several lanes, queues, crossing traffic) →
``simt process`` → ``simt evaluate``; prints the seed report's Table 2 metrics per seed and
pooled. The seeds below were never used while the engine was tuned; pass others with --seeds.

    .venv/bin/python bench/bench_accuracy.py [--seeds 7001 7002 7003] [--seconds 90]

It also breaks the truth events down by kind (entry, exit) and by how fast the vehicle's front
crosses the point (under 1, 1-3, 3 or more px/frame: a car creeping into a queue that reaches
back beyond the scanline crosses its first point at a fraction of a pixel per frame), with how
many were matched and why the others were lost.

Then the loss budget (:func:`loss_budget`: truth events with a detected event 0.5–2 s away or
none within 2 s, the vehicles no track follows by their passage, detected events and tracks
that match nothing) and the whole-chain speed error pooled over the tracks of all seeds
(``bench_calibration.py --chain`` scores one scene the same way).
"""

from __future__ import annotations

import argparse
import csv
import json
import subprocess
import sys
import tempfile
import time
from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from bench_calibration import ChainMatch

HELD_OUT = (7001, 7002, 7003)


def run(cmd: list[str]) -> None:
    r = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if r.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed:\n{r.stderr[-3000:]}")


SPEED_CLASSES = ((0.0, 1.0, "<1 px/frame"), (1.0, 3.0, "1-3 px/frame"), (3.0, np.inf, ">=3 px/frame"))


def event_speeds(scene: Path, events_csv: Path) -> list[tuple[str, str, str]]:
    """(kind, speed class, outcome) of every truth event of one scene.

    The speed is the truth front's (``s_px``) over the 10 frames around the event; the truth is
    read as ``simt evaluate`` reads it.
    """
    from simt.commands.evaluate import load_inputs

    inputs = load_inputs(scene, scene / "run" / "trajectories.csv")
    fronts = {(t.scanline_id, str(t.id)): t for t in inputs["truth_tracks"]}
    out = []
    with events_csv.open(newline="") as fh:
        for r in csv.DictReader(fh):
            t = fronts.get((r["scanline_id"], r["vehicle_id"]))
            v = np.nan
            if t is not None and t.frame.size >= 3:
                i = int(np.clip(np.searchsorted(t.time_s, float(r["truth_time_s"])), 1, t.frame.size - 1))
                j0, j1 = max(0, i - 5), min(t.frame.size - 1, i + 5)
                v = (t.s_px[j1] - t.s_px[j0]) / max(1, t.frame[j1] - t.frame[j0])
            cls = next((name for lo, hi, name in SPEED_CLASSES if lo <= v < hi), "unknown")
            out.append((r["kind"], cls, r["outcome"]))
    return out


#: what part of its passage a truth vehicle has inside the clip
PASSAGE_CLASSES = {
    (True, True): "enters and leaves",
    (True, False): "still inside at the end",
    (False, True): "inside from the start",
    (False, False): "inside all the clip",
}


def event_passages(scene: Path, events_csv: Path) -> list[tuple[str, str, str]]:
    """(passage class, kind, outcome) of every truth event of one scene.

    The class says whether the vehicle's entry and exit both fall inside the clip; a vehicle
    still inside at the end has only its entry (it arrived at the last red's queue, say).
    """
    with (scene / "truth_events.csv").open(newline="") as fh:
        te = {
            (r["scanline_id"], r["vehicle_id"]): (bool(r["entry_time_s"]), bool(r["exit_time_s"]))
            for r in csv.DictReader(fh)
        }
    out = []
    with events_csv.open(newline="") as fh:
        for r in csv.DictReader(fh):
            has = te.get((r["scanline_id"], r["vehicle_id"]), (False, False))
            out.append((PASSAGE_CLASSES[has], r["kind"], r["outcome"]))
    return out


#: metres of road per scanline pixel at the event's point (upper bounds of the classes)
RESOLUTION_CLASSES = ((0.05, "< 0.05 m/px"), (0.1, "0.05-0.1 m/px"), (0.2, "0.1-0.2 m/px"),
                      (0.4, "0.2-0.4 m/px"), (np.inf, ">= 0.4 m/px"))


def event_resolutions(scene: Path, events_csv: Path) -> list[tuple[str, str, str]]:
    """(kind, ground resolution class, outcome) of every truth event of one scene.

    The resolution is the road length one scanline pixel covers at the event's end point (the
    median over its first or last 5 pixels), from the scene's true camera: a scanline whose
    first point lies far from the camera sees its arrivals a few pixels long.
    """
    from jobs.process import _parse_calibration
    from pipeline.engine import _ground_arclength, end_resolution
    from pipeline.scanline import parse_scanlines

    camera = _parse_calibration(json.loads((scene / "camera.json").read_text()))
    res: dict[str, tuple[float, float]] = {}
    for sl in parse_scanlines(json.loads((scene / "scanlines.json").read_text())):
        m = end_resolution(_ground_arclength(camera, sl.pixels()))
        if m is not None:
            res[sl.id] = m
    out = []
    with events_csv.open(newline="") as fh:
        for r in csv.DictReader(fh):
            m = res.get(r["scanline_id"])
            cls = "unknown"
            if m is not None:
                v = m[0] if r["kind"] == "entry" else m[1]
                cls = next(name for hi, name in RESOLUTION_CLASSES if v < hi)
            out.append((r["kind"], cls, r["outcome"]))
    return out


#: traffic on a scanline, against the camera: its first point farther from the camera's foot
DIRECTION_CLASSES = ("towards camera", "away from camera", "unknown")


def scanline_directions(scene: Path) -> dict[str, str]:
    """Scanline id → whether its traffic drives towards the camera or away from it.

    Towards the camera when the scanline's first point lies farther from the camera's foot on
    the ground than its last point (the scene's true camera); scanlines whose ends miss the
    ground are left out.
    """
    from jobs.process import _parse_calibration
    from pipeline.scanline import parse_scanlines

    camera = _parse_calibration(json.loads((scene / "camera.json").read_text()))
    foot = np.asarray(camera.camera_position, dtype=float)[:2]
    where: dict[str, str] = {}
    for sl in parse_scanlines(json.loads((scene / "scanlines.json").read_text())):
        ends = camera.pixel_to_ground(np.asarray([sl.points[0], sl.points[-1]], dtype=float))
        if np.all(np.isfinite(ends)):
            d0, d1 = np.linalg.norm(ends[:, :2] - foot, axis=1)
            where[sl.id] = DIRECTION_CLASSES[0] if d0 > d1 else DIRECTION_CLASSES[1]
    return where


#: where a speed sample of a matched track lies (:func:`speed_samples`), in print order
SAMPLE_KINDS = (
    "measured, on its vehicle",
    "measured, off it",
    "inferred head",
    "inferred gap",
    "inferred tail",
)


def speed_samples(
    where: dict[str, str], matches: list[ChainMatch]
) -> dict[tuple[str, str], list[float]]:
    """Relative speed errors (%) of matched tracks' samples by (direction, sample kind).

    ``where`` is :func:`scanline_directions` of the scene, ``matches`` come from
    :func:`bench_calibration.chain_matches`. A measured sample is *off
    its vehicle* when its front is more than ``ON_VEHICLE_PX`` from the truth's: the tracker
    followed something else there, whatever the speed estimator does.
    """
    from bench_calibration import ON_VEHICLE_PX

    out: dict[tuple[str, str], list[float]] = {}
    names = {"head": SAMPLE_KINDS[2], "gap": SAMPLE_KINDS[3], "tail": SAMPLE_KINDS[4]}
    for m in matches:
        rel = (m.speed_mps - m.true_mps) / m.true_mps * 100
        on = np.abs(m.ds_px) <= ON_VEHICLE_PX
        direction = where.get(m.scanline_id, DIRECTION_CLASSES[2])
        for k, kind in enumerate(m.kind):
            if kind == "measured":
                name = SAMPLE_KINDS[0] if on[k] else SAMPLE_KINDS[1]
            else:
                name = names[str(kind)]
            out.setdefault((direction, name), []).append(float(rel[k]))
    return out


def speed_by_resolution(
    where: dict[str, str], matches: list[ChainMatch]
) -> dict[tuple[str, str], list[float]]:
    """Relative speed errors (%) of matched tracks' samples by (direction, ground resolution).

    The resolution class (:data:`RESOLUTION_CLASSES`) is the road one scanline pixel covers
    at the true front (:attr:`bench_calibration.ChainMatch.m_per_px`). Approaching vehicles
    are first seen in the far field, where a pixel is most of a metre; that is where their
    speeds err.
    """
    out: dict[tuple[str, str], list[float]] = {}
    for m in matches:
        rel = (m.speed_mps - m.true_mps) / m.true_mps * 100
        direction = where.get(m.scanline_id, DIRECTION_CLASSES[2])
        for k in range(rel.size):
            res = next(name for top, name in RESOLUTION_CLASSES if m.m_per_px[k] < top)
            out.setdefault((direction, res), []).append(float(rel[k]))
    return out


def error_cells(errors: dict[tuple[str, str], list[float]], key: str) -> list[dict[str, Any]]:
    """Rows of relative speed errors by (direction, ``key`` class) for the JSON summary."""
    return [
        {
            "direction": d,
            key: c,
            "samples": len(v),
            "median_abs_error_pct": float(np.median(np.abs(v))),
            "median_error_pct": float(np.median(v)),
        }
        for (d, c), v in sorted(errors.items())
    ]


def print_error_cells(
    title: str, rows: list[dict[str, Any]], key: str, classes: Sequence[str]
) -> None:
    """Print :func:`error_cells` rows: per direction and class, the share of the direction's
    samples, the median |error| and the median signed error."""
    if not rows:
        return
    print(f"{title}: share of the direction's samples, median |error| (median signed error)")
    for d in DIRECTION_CLASSES:
        cells = {r[key]: r for r in rows if r["direction"] == d}
        n_dir = sum(r["samples"] for r in cells.values())
        for c in classes:
            if c in cells:
                r = cells[c]
                print(
                    f"  {d:16} {c:24} {100 * r['samples'] / n_dir:5.1f} %  "
                    f"{r['median_abs_error_pct']:6.2f} % ({r['median_error_pct']:+.2f} %)"
                )


def event_directions(where: dict[str, str], events_csv: Path) -> list[tuple[str, str, str]]:
    """(direction, kind, outcome) of every truth event of one scene.

    ``where`` is :func:`scanline_directions` of the scene. On a high pole at an intersection
    the scanlines whose traffic drives towards the camera are the approaches, whose entries
    are far away and whose queues wait in the far field.
    """
    with events_csv.open(newline="") as fh:
        return [
            (where.get(r["scanline_id"], DIRECTION_CLASSES[2]), r["kind"], r["outcome"])
            for r in csv.DictReader(fh)
        ]


def hidden_end_events(summary_json: Path, events_csv: Path) -> Counter[str]:
    """Truth events at the scanline ends ``simt process`` warns are hidden, and matched.

    A ``hidden_entry`` (``hidden_exit``) warning says the pixels next to the first (last)
    point never show the traffic: the entries (exits) of that scanline cannot be seen there,
    not even by a person counting from the video, as the seed report's validation did.
    """
    warnings = json.loads(summary_json.read_text()).get("warnings", [])
    hidden = {
        (w["scanline_id"], "entry" if w["code"] == "hidden_entry" else "exit")
        for w in warnings
        if w["code"] in ("hidden_entry", "hidden_exit")
    }
    out: Counter[str] = Counter()
    with events_csv.open(newline="") as fh:
        for r in csv.DictReader(fh):
            hit = (r["scanline_id"], r["kind"]) in hidden
            ok = r["outcome"] == "matched"
            out["events"] += 1
            out["matched"] += ok
            out["hidden"] += hit
            out["hidden matched"] += hit and ok
    return out


def loss_budget(
    scene: Path, trajectories: Path, events_csv: Path, total: dict[str, Any]
) -> Counter[str]:
    """Where one scene's time accuracy is lost (pooled and printed by :func:`main`).

    Truth events are matched to detected ones as ``simt evaluate`` matches them (±0.5 s, one
    to one, the clip rule); the ones left are matched again at ±2 s (``near``: a detected
    event of the right kind is there, but mistimed) or not (``none``). Truth events no track
    follows (``no_track`` in ``events.csv``) are split by their vehicle's passage: it waits
    for more than a tenth of it (true ground speed under 0.5 m/s), it lasts under 5 s, or
    other. Detected tracks that follow no truth vehicle within the 25 px gate (from the
    scene's ``simt evaluate`` report ``total``) are counted, and the detected events that match
    no truth event.
    """
    from pipeline.evaluate import in_clip, match_times, track_events
    from simt.commands.evaluate import load_inputs

    inp = load_inputs(scene, trajectories)
    clip = inp["clip_range_s"]
    c: Counter[str] = Counter()
    c["tracks"] += total["detected_count"]
    c["tracks following no vehicle"] += total["detected_count"] - total["matched_tracks"]
    for sid, length in inp["lengths"].items():
        det_tracks = [d for d in inp["detected_tracks"] if d.scanline_id == sid]
        events = [track_events(d, length) for d in det_tracks]
        for k, kind in enumerate(("entry", "exit")):
            det = [e[k] for e in events if e[k] is not None and in_clip(e[k], clip)]
            tru = [e.time_s for e in inp["truth_events"] if e.scanline_id == sid and e.kind == kind]
            m = match_times(tru, det, 0.5)
            rest_t = sorted(set(range(len(tru))) - {i for i, _, _ in m})
            rest_d = sorted(set(range(len(det))) - {j for _, j, _ in m})
            near = match_times([tru[i] for i in rest_t], [det[j] for j in rest_d], 2.0)
            c["truth events"] += len(tru)
            c["matched"] += len(m)
            c["near"] += len(near)
            c["none"] += len(rest_t) - len(near)
            c["detected events unmatched"] += len(rest_d)
            c["detected events with no truth within 2 s"] += len(rest_d) - len(near)
    # the vehicles no track follows, by their passage (true ground speed from truth.csv)
    pts: dict[tuple[str, str], list[tuple[float, float, float]]] = {}
    with (scene / "truth.csv").open(newline="") as fh:
        for r in csv.DictReader(fh):
            pts.setdefault((r["vehicle_id"], r["scanline_id"]), []).append(
                (float(r["time_s"]), float(r["x"]), float(r["y"]))
            )
    with events_csv.open(newline="") as fh:
        for r in csv.DictReader(fh):
            if r["outcome"] != "no_track":
                continue
            a = np.array(sorted(pts.get((r["vehicle_id"], r["scanline_id"]), [])))
            if a.shape[0] < 3:
                c["no_track: under 5 s"] += 1
                continue
            v = np.hypot(np.gradient(a[:, 1], a[:, 0]), np.gradient(a[:, 2], a[:, 0]))
            if float(np.mean(v < 0.5)) > 0.1:
                c["no_track: waits"] += 1
            elif a[-1, 0] - a[0, 0] < 5.0:
                c["no_track: under 5 s"] += 1
            else:
                c["no_track: other"] += 1
    return c


def _print_breakdown(
    title: str, counts: Counter[tuple[str, str, str]], rows: list[tuple[str, tuple[str, str]]]
) -> None:
    """One line per (label, key) with events: matched / all, then the lost ones by cause."""
    print(title)
    for label, key in rows:
        cell = {o: n for (a, b, o), n in counts.items() if (a, b) == key}
        if not cell:
            continue
        causes = ", ".join(f"{o} {n}" for o, n in sorted(cell.items()) if o != "matched")
        print(f"  {label}: {cell.get('matched', 0)} / {sum(cell.values())} ({causes})")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, nargs="+", default=list(HELD_OUT))
    ap.add_argument("--seconds", type=int, default=90)
    ap.add_argument("--size", default="1280x720")
    ap.add_argument("--work", type=Path, default=None, help="keep scenes here (default: a temp dir)")
    ap.add_argument("--json", type=Path, default=None, help="write the results here")
    ap.add_argument(
        "--reuse",
        action="store_true",
        help="keep scenes already rendered in --work (same seed, seconds and size)",
    )
    ap.add_argument("--params", type=Path, default=None, help="EngineParams overrides for simt process")
    args = ap.parse_args()

    from bench_calibration import chain_matches, match_errors  # the scoring of --chain

    simt = [sys.executable, "-m", "simt"]
    work = args.work or Path(tempfile.mkdtemp(prefix="simt-acc-"))
    rows = []
    pooled = {"truth": 0, "detected": 0, "detected_err": 0, "events": 0, "matched": 0}
    lost: dict[str, int] = {}
    by_speed: Counter[tuple[str, str, str]] = Counter()
    by_passage: Counter[tuple[str, str, str]] = Counter()
    by_res: Counter[tuple[str, str, str]] = Counter()
    by_dir: Counter[tuple[str, str, str]] = Counter()
    budget: Counter[str] = Counter()
    visible: Counter[str] = Counter()
    chain: list[float] = []
    chain_measured: list[float] = []
    samples: dict[tuple[str, str], list[float]] = {}
    by_res_speed: dict[tuple[str, str], list[float]] = {}
    for seed in args.seeds:
        scene = work / f"seed{seed}"
        t0 = time.perf_counter()
        if not (args.reuse and (scene / "video.mp4").is_file()):
            run([*simt, "synth", str(scene), "--seed", str(seed), "--seconds", str(args.seconds), "--size", args.size])  # fmt: skip
        t1 = time.perf_counter()
        run([*simt, "process", str(scene / "video.mp4"), "--scanlines", str(scene / "scanlines.json"),
             "--calibration", str(scene / "camera.json"), "--out", str(scene / "run"),
             *(["--params", str(args.params)] if args.params else [])])  # fmt: skip
        t2 = time.perf_counter()
        run([*simt, "evaluate", "--truth", str(scene), "--trajectories", str(scene / "run" / "trajectories.csv"),
             "--out", str(scene / "eval.json"), "--events", str(scene / "events.csv")])  # fmt: skip
        total = json.loads((scene / "eval.json").read_text())["total"]
        by_speed.update(event_speeds(scene, scene / "events.csv"))
        by_passage.update(event_passages(scene, scene / "events.csv"))
        by_res.update(event_resolutions(scene, scene / "events.csv"))
        where = scanline_directions(scene)
        by_dir.update(event_directions(where, scene / "events.csv"))
        visible.update(hidden_end_events(scene / "run" / "summary.json", scene / "events.csv"))
        budget.update(
            loss_budget(scene, scene / "run" / "trajectories.csv", scene / "events.csv", total)
        )
        matches = chain_matches(scene, scene / "run" / "trajectories.csv")
        per_track, per_track_measured = match_errors(matches)
        for key, errs in speed_samples(where, matches).items():
            samples.setdefault(key, []).extend(errs)
        for key, errs in speed_by_resolution(where, matches).items():
            by_res_speed.setdefault(key, []).extend(errs)
        chain += per_track
        chain_measured += per_track_measured
        per = json.loads((scene / "eval.json").read_text())["scanlines"]
        err = sum(abs(s["detected_count"] - s["truth_count"]) for s in per)
        pooled["truth"] += total["truth_count"]
        pooled["detected"] += total["detected_count"]
        for k, n in total.get("lost_events", {}).items():
            lost[k] = lost.get(k, 0) + n
        pooled["detected_err"] += err
        pooled["events"] += total["truth_events"]
        pooled["matched"] += total["matched_events"]
        rows.append(
            {
                "seed": seed,
                "vehicles": total["truth_count"],
                "detected": total["detected_count"],
                "count_accuracy": total["count_accuracy"],
                "count_accuracy_per_scanline_abs": 1 - err / max(1, total["truth_count"]),
                "time_accuracy": total["time_accuracy"],
                "time_error_median_s": total["time_error_median_s"],
                "position_error_median_px": total["position_error_median_px"],
                "synth_s": round(t1 - t0, 1),
                "process_s": round(t2 - t1, 1),
            }
        )
    print(f"{'seed':>6} {'veh':>5} {'det':>5} {'count%':>7} {'count%/sl':>9} {'time%':>6} {'med|dt|':>7} {'pos px':>7}")
    for r in rows:
        print(
            f"{r['seed']:>6} {r['vehicles']:>5} {r['detected']:>5} {100 * r['count_accuracy']:7.2f} "
            f"{100 * r['count_accuracy_per_scanline_abs']:9.2f} {100 * r['time_accuracy']:6.2f} "
            f"{r['time_error_median_s'] or 0:7.2f} {r['position_error_median_px'] or 0:7.1f}"
        )
    summary: dict[str, Any] = {
        "seeds": rows,
        "pooled_count_accuracy_per_scanline_abs": 1 - pooled["detected_err"] / max(1, pooled["truth"]),
        "pooled_count_accuracy_total": 1
        - abs(pooled["detected"] - pooled["truth"]) / max(1, pooled["truth"]),
        "pooled_time_accuracy": pooled["matched"] / max(1, pooled["events"]),
        "pooled_lost_events": lost,
        "events_by_speed": [
            {"kind": k, "speed": c, "outcome": o, "n": n} for (k, c, o), n in sorted(by_speed.items())
        ],
        "events_by_passage": [
            {"passage": c, "kind": k, "outcome": o, "n": n}
            for (c, k, o), n in sorted(by_passage.items())
        ],
        "events_by_direction": [
            {"direction": c, "kind": k, "outcome": o, "n": n}
            for (c, k, o), n in sorted(by_dir.items())
        ],
        "events_by_ground_resolution": [
            {"kind": k, "resolution": c, "outcome": o, "n": n} for (k, c, o), n in sorted(by_res.items())
        ],
        "loss_budget": dict(budget),
        "events_at_hidden_ends": dict(visible),
        "whole_chain_speed_error_pct": {
            "tracks": len(chain),
            "median": float(np.median(chain)) if chain else None,
            "share_under_3pct": float(np.mean(np.asarray(chain) < 3.0)) if chain else None,
            "median_measured_only": float(np.median(chain_measured)) if chain_measured else None,
        },
        "speed_samples": error_cells(samples, "kind"),
        "speed_samples_by_resolution": error_cells(by_res_speed, "resolution"),
        "targets": {"count_accuracy": 0.97, "time_accuracy": 0.95, "speed_error_pct": 3.0},
    }
    print(
        f"pooled: count accuracy {100 * summary['pooled_count_accuracy_total']:.2f} % (total), "
        f"{100 * summary['pooled_count_accuracy_per_scanline_abs']:.2f} % "
        f"(sum of per-scanline |errors|), point-level time accuracy {100 * summary['pooled_time_accuracy']:.2f} %"
    )
    n_ev = max(1, pooled["events"])
    print(
        "truth events not matched, by cause (each scene's events.csv lists them): "
        + ", ".join(f"{k} {n} ({100 * n / n_ev:.1f} %)" for k, n in lost.items())
    )
    kinds = ("entry", "exit")
    _print_breakdown(
        "truth events by kind and front speed at the point: matched / all (lost by cause)",
        by_speed,
        [(f"{k:5} {c:>13}", (k, c)) for k in kinds for *_, c in (*SPEED_CLASSES, (0, 0, "unknown"))],
    )
    _print_breakdown(
        "truth events by the vehicle's passage in the clip: matched / all (lost by cause)",
        by_passage,
        [(f"{c:>23} {k:5}", (c, k)) for c in PASSAGE_CLASSES.values() for k in kinds],
    )
    _print_breakdown(
        "truth events by the scanline's traffic against the camera: matched / all (lost by cause)",
        by_dir,
        [(f"{c:>16} {k:5}", (c, k)) for c in DIRECTION_CLASSES for k in kinds],
    )
    _print_breakdown(
        "truth events by the road length a scanline pixel covers at the point: matched / all",
        by_res,
        [(f"{k:5} {c:>14}", (k, c)) for k in kinds for _, c in (*RESOLUTION_CLASSES, (0, "unknown"))],
    )
    n_t = max(1, budget["truth events"])
    print(
        f"loss budget: of {budget['truth events']} truth events {budget['matched']} matched "
        f"(±0.5 s), {budget['near']} ({100 * budget['near'] / n_t:.1f} %) have a detected event "
        f"0.5–2 s away, {budget['none']} ({100 * budget['none'] / n_t:.1f} %) none within 2 s; "
        f"no track follows the vehicle of {sum(n for k, n in budget.items() if k.startswith('no_track'))}"
        f" (it waits: {budget['no_track: waits']}, passage under 5 s: "
        f"{budget['no_track: under 5 s']}, other: {budget['no_track: other']}); "
        f"{budget['detected events unmatched']} detected events match no truth event "
        f"({budget['detected events with no truth within 2 s']} none within 2 s); "
        f"{budget['tracks following no vehicle']} of {budget['tracks']} tracks follow no vehicle"
    )
    n_vis = visible["events"] - visible["hidden"]
    print(
        f"{visible['hidden']} truth events lie at scanline ends that simt process warns are "
        f"hidden (hidden_entry / hidden_exit: a pole or a sign covers them; {visible['hidden matched']}"
        f" of them matched); the time accuracy over the other {n_vis} is "
        f"{100 * (visible['matched'] - visible['hidden matched']) / max(1, n_vis):.2f} %"
    )
    wc = summary["whole_chain_speed_error_pct"]
    if wc["tracks"]:
        print(
            f"whole chain, pooled over tracks: median of each track's median |speed error| "
            f"{wc['median']:.2f} % over {wc['tracks']} tracks ({100 * wc['share_under_3pct']:.0f} % "
            f"of them under 3 %; measured samples only {wc['median_measured_only'] or 0:.2f} %)"
        )
    print_error_cells(
        "speed samples of matched tracks (true speed over 2 m/s), by where they lie",
        summary["speed_samples"], "kind", SAMPLE_KINDS,
    )  # fmt: skip
    print_error_cells(
        "the same samples by the road a scanline pixel covers at the true front",
        summary["speed_samples_by_resolution"], "resolution", [c for _, c in RESOLUTION_CLASSES],
    )  # fmt: skip
    if args.json:
        args.json.write_text(json.dumps(summary, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
