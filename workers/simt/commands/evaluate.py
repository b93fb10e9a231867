"""``simt evaluate``: accuracy of detected trajectories against a ``simt synth`` ground truth."""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

HELP = """Compare DIR/trajectories.csv (from `simt process`) with the ground truth of a `simt synth`
folder: count accuracy per scanline and total (1 - |detected - truth| / truth), point-level
time accuracy of entry/exit events matched one-to-one within ±TOL s, and the position error
along the scanline of matched tracks. Prints a table and writes a JSON report."""

REQUIRED_TRAJ = ("track_id", "scanline_id", "frame", "time_s", "s_px")
REQUIRED_TRUTH = ("vehicle_id", "scanline_id", "frame", "time_s", "s_px")


class EvaluateInputError(ValueError):
    """Unusable evaluation input (missing file, column or bad value)."""


def register(subparsers: Any) -> None:
    """Add the ``evaluate`` subcommand.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The ``simt`` subparsers.
    """
    p = subparsers.add_parser(
        "evaluate", help="score trajectories against synthetic ground truth", description=HELP
    )
    p.add_argument(
        "--truth",
        required=True,
        type=Path,
        metavar="GT",
        help="a `simt synth` OUTDIR, or its truth.csv",
    )
    p.add_argument(
        "--trajectories",
        required=True,
        type=Path,
        metavar="CSV",
        help="trajectories.csv from `simt process`",
    )
    p.add_argument(
        "--out", type=Path, default=None, metavar="REPORT.json", help="write the JSON report here"
    )
    p.add_argument(
        "--tolerance",
        type=float,
        default=0.5,
        metavar="S",
        help="event matching tolerance in seconds (default 0.5)",
    )
    p.add_argument(
        "--edge-px",
        type=float,
        default=6.0,
        help="a track starting/ending this close to an end point has that event (default 6)",
    )
    p.add_argument(
        "--gate-px",
        type=float,
        default=25.0,
        help="max median |s| difference for matching tracks (default 25)",
    )
    p.add_argument(
        "--min-frames",
        type=int,
        default=1,
        help="ignore tracks shorter than this many frames (default 1)",
    )
    p.add_argument(
        "--events",
        type=Path,
        default=None,
        metavar="EVENTS.csv",
        help="write one row per truth event: what became of it (matched, no_track, "
        "track_lacks_event, off_early, off_late) with the times and the track id",
    )
    p.add_argument(
        "--pictures",
        type=Path,
        default=None,
        metavar="DIR",
        help="write DIR/<scanline id>.png: the STmap pictures `simt process` wrote next to "
        "the trajectories (stmaps/), with the truth fronts and every truth event marked by "
        "what became of it",
    )
    p.add_argument("--json", action="store_true", help="print the JSON report instead of the table")
    p.set_defaults(handler=run)


def _read_csv(path: Path, required: tuple[str, ...]) -> dict[str, list[str]]:
    if not path.is_file():
        raise EvaluateInputError(f"{path} does not exist or is not a file")
    try:
        with path.open(newline="") as fh:
            reader = csv.reader(fh)
            header = next(reader, None)
            if header is None:
                raise EvaluateInputError(f"{path} is empty")
            header = [h.strip() for h in header]
            missing = [c for c in required if c not in header]
            if missing:
                raise EvaluateInputError(
                    f"{path} lacks column(s) {', '.join(missing)} (has {', '.join(header)})"
                )
            cols: dict[str, list[str]] = {h: [] for h in header}
            for line_no, row in enumerate(reader, start=2):
                if not row:
                    continue
                if len(row) != len(header):
                    raise EvaluateInputError(
                        f"{path}:{line_no}: {len(row)} fields, expected {len(header)}"
                    )
                for h, v in zip(header, row, strict=True):
                    cols[h].append(v)
    except UnicodeDecodeError as exc:
        raise EvaluateInputError(f"{path} is not a text CSV file") from exc
    return cols


def _floats(values: list[str], path: Path, col: str) -> np.ndarray:
    try:
        return np.array(
            [float(v) if v.strip() != "" else math.nan for v in values], dtype=np.float64
        )
    except ValueError as exc:
        raise EvaluateInputError(f"{path}: column {col} has a non-numeric value ({exc})") from exc


def load_inputs(truth: Path, trajectories: Path) -> dict[str, Any]:
    """Read the truth folder and the trajectories into evaluation inputs.

    Raises
    ------
    EvaluateInputError
    """
    from pipeline.evaluate import Event, group_tracks

    if not truth.exists():
        raise EvaluateInputError(
            f"ground truth {truth} does not exist (give a `simt synth` folder or its truth.csv)"
        )
    gt_dir = truth if truth.is_dir() else truth.parent
    truth_csv = truth if truth.is_file() else gt_dir / "truth.csv"
    events_csv = gt_dir / "truth_events.csv"
    scan_json = gt_dir / "scanlines.json"
    for p in (truth_csv, events_csv, scan_json):
        if not p.is_file():
            raise EvaluateInputError(
                f"ground truth file {p} is missing (GT must be a `simt synth` folder)"
            )
    try:
        sl_obj = json.loads(scan_json.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise EvaluateInputError(f"{scan_json}: {exc}") from exc
    from pipeline.errors import SimtError
    from pipeline.scanline import parse_scanlines

    try:
        scanlines = parse_scanlines(sl_obj)
    except SimtError as exc:
        raise EvaluateInputError(f"{scan_json}: {exc}") from exc
    lengths = {s.id: float(s.arclength()[-1]) for s in scanlines}
    tc = _read_csv(truth_csv, REQUIRED_TRUTH)
    truth_tracks = group_tracks(
        tc["vehicle_id"],
        tc["scanline_id"],
        _floats(tc["frame"], truth_csv, "frame").astype(np.int64),
        _floats(tc["time_s"], truth_csv, "time_s"),
        _floats(tc["s_px"], truth_csv, "s_px"),
        _floats(tc["s_px_ground"], truth_csv, "s_px_ground") if "s_px_ground" in tc else None,
    )
    ec = _read_csv(events_csv, ("vehicle_id", "scanline_id", "entry_time_s", "exit_time_s"))
    events: list[Event] = []
    for kind in ("entry", "exit"):
        vals = _floats(ec[f"{kind}_time_s"], events_csv, f"{kind}_time_s")
        for vid, sid, v in zip(ec["vehicle_id"], ec["scanline_id"], vals, strict=True):
            if math.isfinite(v):
                events.append(Event(vid, sid, kind, float(v)))
    dc = _read_csv(trajectories, REQUIRED_TRAJ)
    frames = _floats(dc["frame"], trajectories, "frame")
    if frames.size and not np.all(np.isfinite(frames)):
        raise EvaluateInputError(f"{trajectories}: column frame has empty values")
    det_tracks = group_tracks(
        dc["track_id"],
        dc["scanline_id"],
        frames.astype(np.int64),
        _floats(dc["time_s"], trajectories, "time_s"),
        _floats(dc["s_px"], trajectories, "s_px"),
    )
    t_last = 0.0
    scene_json = gt_dir / "scene.json"
    if scene_json.is_file():
        try:
            sc = json.loads(scene_json.read_text())
            t_last = (int(sc["frames"]) - 1) / float(sc["fps"])
        except (OSError, ValueError, KeyError, TypeError):
            t_last = 0.0
    if t_last <= 0 and truth_tracks:
        t_last = float(max(t.time_s.max() for t in truth_tracks))
    return {
        "scanlines": scanlines,
        "truth_tracks": truth_tracks,
        "truth_events": events,
        "detected_tracks": det_tracks,
        "lengths": lengths,
        "clip_range_s": (0.0, t_last),
        "truth_csv": str(truth_csv),
    }


def _pct(x: float | None) -> str:
    return "   -  " if x is None else f"{100 * x:6.2f}"


def _num(x: float | None, nd: int = 1) -> str:
    return "  -" if x is None else f"{x:.{nd}f}"


def format_table(report: dict[str, Any]) -> str:
    """Human-readable table of a report."""
    head = (
        f"{'scanline':<12} {'truth':>5} {'det':>5} {'count%':>7} | {'events':>6} {'match':>5} {'time%':>7} "
        f"{'med|dt|':>7} | {'trk':>4} {'s med':>6} {'s p95':>6} {'gnd med':>7}"
    )
    lines = [head, "-" * len(head)]
    for r in [*report["scanlines"], report["total"]]:
        if r["scanline_id"] == "TOTAL":
            lines.append("-" * len(head))
        lines.append(
            f"{r['scanline_id']:<12} {r['truth_count']:>5} {r['detected_count']:>5} {_pct(r['count_accuracy']):>7} | "
            f"{r['truth_events']:>6} {r['matched_events']:>5} {_pct(r['time_accuracy']):>7} {_num(r['time_error_median_s'], 2):>7} | "
            f"{r['matched_tracks']:>4} {_num(r['position_error_median_px']):>6} {_num(r['position_error_p95_px']):>6} "
            f"{_num(r['position_error_ground_median_px']):>7}"
        )
    tot = report["total"]
    lines.append(
        f"total count accuracy {_pct(tot['count_accuracy']).strip()} %, point-level time accuracy "
        f"{_pct(tot['time_accuracy']).strip()} % pooled / {_pct(tot['time_accuracy_mean']).strip()} % mean of scanlines "
        f"(±{report['params']['tolerance_s']:g} s)"
    )
    lost = tot.get("lost_events") or {}
    if any(lost.values()):
        lines.append(
            "events not matched: "
            + ", ".join(f"{k.replace('_', ' ')} {n}" for k, n in lost.items())
            + " (--events EVENTS.csv lists them)"
        )
    if report["unknown_scanlines"]:
        lines.append(
            f"note: scanline ids not in the truth were ignored: {', '.join(report['unknown_scanlines'])}"
        )
    return "\n".join(lines)


EVENT_COLUMNS = (
    "scanline_id",
    "vehicle_id",
    "kind",
    "truth_time_s",
    "detected_time_s",
    "error_s",
    "track_id",
    "outcome",
)


def write_events(path: Path, events: list[dict[str, Any]]) -> None:
    """EVENTS.csv: one row per truth event (empty cells where there is no value)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(EVENT_COLUMNS)
        for e in events:
            w.writerow(
                [
                    "" if e[c] is None else (f"{e[c]:.4f}" if isinstance(e[c], float) else e[c])
                    for c in EVENT_COLUMNS
                ]
            )


def _picture_stride(frames: int, width: int) -> float:
    """Frames per column of a ``simt process`` STmap picture ``width`` columns wide.

    The pictures keep every ``2**k``-th frame (:class:`pipeline.stmap.PictureAccumulator`);
    when no power of two gives that width (a picture from elsewhere) the mean spacing is used.
    """
    if width <= 0 or frames <= 0:
        return 1.0
    for k in range(0, 31):
        if math.ceil(frames / 2**k) == width:
            return float(2**k)
    return frames / width


def write_pictures(
    out_dir: Path, trajectories: Path, inp: dict[str, Any], events: list[dict[str, Any]]
) -> list[Path]:
    """``--pictures``: the evaluation drawn over each scanline's STmap picture.

    Raises
    ------
    EvaluateInputError
        No STmap pictures or no summary.json next to the trajectories, or DIR not writable.
    """
    import cv2

    from pipeline.render import render_evaluation

    run_dir = trajectories.parent
    summary_path = run_dir / "summary.json"
    stmaps = run_dir / "stmaps"
    if not summary_path.is_file():
        raise EvaluateInputError(f"--pictures needs {summary_path} (written by `simt process`)")
    try:
        summary = json.loads(summary_path.read_text())
        frames, fps = int(summary["frames"]), float(summary["fps"])
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise EvaluateInputError(f"{summary_path}: no frames/fps ({exc})") from exc
    scanlines = inp["scanlines"]
    found = {s.id: stmaps / f"{s.id}.png" for s in scanlines if (stmaps / f"{s.id}.png").is_file()}
    if not found:
        raise EvaluateInputError(
            f"--pictures: no STmap pictures in {stmaps} (run `simt process` without --no-stmaps)"
        )
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise EvaluateInputError(f"cannot create {out_dir}: {exc}") from exc
    written: list[Path] = []
    for sl in scanlines:
        if sl.id not in found:
            continue
        raw = cv2.imread(str(found[sl.id]), cv2.IMREAD_COLOR)
        if raw is None:
            raise EvaluateInputError(f"{found[sl.id]} is not a readable picture")
        img = np.asarray(raw, dtype=np.uint8)
        stride = _picture_stride(frames, int(img.shape[1]))
        arc = sl.arclength()
        idx = np.arange(arc.size, dtype=np.float64)
        truth = [
            (t.frame.astype(np.float64), np.interp(t.s_px, arc, idx))
            for t in inp["truth_tracks"]
            if t.scanline_id == sl.id
        ]
        evs = [
            (e["kind"], float(e["truth_time_s"]) * fps, str(e["outcome"]))
            for e in events
            if e["scanline_id"] == sl.id and e["truth_time_s"] is not None
        ]
        n_ok = sum(1 for _, _, o in evs if o == "matched")
        title = (
            f"{sl.id}: truth fronts white, detected in colour; {n_ok}/{len(evs)} truth events "
            "matched (entry: top row, exit: bottom row)"
        )
        pic = render_evaluation(img, stride, truth, evs, title)
        path = out_dir / f"{sl.id}.png"
        if not cv2.imwrite(str(path), pic):
            raise EvaluateInputError(f"cannot write {path}")
        written.append(path)
    return written


def run(args: argparse.Namespace) -> int:
    """Run ``simt evaluate``; returns the exit code."""
    from pipeline.evaluate import evaluate

    if not (args.tolerance > 0):
        print("simt evaluate: --tolerance must be > 0", file=sys.stderr)
        return 2
    try:
        inp = load_inputs(args.truth, args.trajectories)
    except EvaluateInputError as exc:
        print(f"simt evaluate: {exc}", file=sys.stderr)
        return 2
    report = evaluate(
        inp["truth_tracks"],
        inp["truth_events"],
        inp["detected_tracks"],
        inp["lengths"],
        tolerance_s=args.tolerance,
        edge_px=args.edge_px,
        gate_px=args.gate_px,
        min_frames=args.min_frames,
        clip_range_s=inp["clip_range_s"],
    )
    report["truth"] = inp["truth_csv"]
    report["trajectories"] = str(args.trajectories)
    events = report.pop("events")
    if args.events is not None:
        try:
            write_events(args.events, events)
        except OSError as exc:
            print(f"simt evaluate: cannot write {args.events}: {exc}", file=sys.stderr)
            return 2
    pictures: list[Path] = []
    if args.pictures is not None:
        try:
            pictures = write_pictures(args.pictures, args.trajectories, inp, events)
        except EvaluateInputError as exc:
            print(f"simt evaluate: {exc}", file=sys.stderr)
            return 2
    if args.out is not None:
        try:
            args.out.parent.mkdir(parents=True, exist_ok=True)
            args.out.write_text(json.dumps(report, indent=1))
        except OSError as exc:
            print(f"simt evaluate: cannot write {args.out}: {exc}", file=sys.stderr)
            return 2
    print(json.dumps(report, indent=1) if args.json else format_table(report))
    if pictures and not args.json:
        print(f"pictures: {len(pictures)} written to {args.pictures}")
    return 0
