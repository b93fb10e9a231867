"""Scanlines of the synthetic scene and the ground truth along them.

A scanline follows the projected centre line of one path (lane and movement), from where the
path enters the usable view to where it leaves the intersection (before it merges into a
receiving lane). The truth is the *rendered leading edge* of each vehicle along the pixels of
its own path's scanline (``s_px``: the farthest scanline pixel covered by its projected body,
what an STmap strand edge shows) and its ground front point projected (``s_px_ground``).
Entry and exit times are the (linearly interpolated) moments ``s_px`` crosses the first and the
last point; the scanline is extended virtually beyond both ends so the crossing is
interpolated between frames.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

from pipeline.scanline import Scanline, make_scanline
from pipeline.synth.render import batch_corners, box_parameters, trajectory_poses
from pipeline.synth.scene import COMPASS, MOVEMENT_NAMES, Scene
from pipeline.synth.traffic import Traffic

FloatArray = npt.NDArray[np.float64]

EXTEND_BEFORE_M = 25.0
EXTEND_AFTER_M = 45.0

#: the columns of truth.csv (docs/contracts.md), in file order
TRUTH_COLUMNS = (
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
)


@dataclass(frozen=True)
class SynthScanline:
    """A generated scanline and its relation to a path.

    Attributes
    ----------
    scanline : Scanline
        The scanline (``id`` = path id).
    path : int
        Index of the path in ``Scene.paths``.
    s_range : (float, float)
        Path arclength (metres) covered by the scanline.
    probe_uv : ndarray, shape (M, 2)
        Dense probe points: the scanline pixels plus virtual extensions before and after.
    probe_s : ndarray, shape (M,)
        Their arclength in scanline pixels (negative before the first point, ``> L`` after).
    """

    scanline: Scanline
    path: int
    s_range: tuple[float, float]
    probe_uv: FloatArray
    probe_s: FloatArray

    @property
    def length_px(self) -> float:
        """Arclength of the last point."""
        return float(self.scanline.arclength()[-1])


def _simplify(pts: FloatArray, tol: float) -> FloatArray:
    """Douglas-Peucker simplification keeping the end points."""
    keep = np.zeros(len(pts), dtype=bool)
    keep[0] = keep[-1] = True
    stack = [(0, len(pts) - 1)]
    while stack:
        a, b = stack.pop()
        if b <= a + 1:
            continue
        p, q = pts[a], pts[b]
        d = q - p
        nrm = float(np.hypot(*d))
        seg = pts[a + 1 : b]
        if nrm < 1e-9:
            dist = np.hypot(*(seg - p).T)
        else:
            dist = np.abs(d[0] * (seg[:, 1] - p[1]) - d[1] * (seg[:, 0] - p[0])) / nrm
        i = int(np.argmax(dist))
        if dist[i] > tol:
            m = a + 1 + i
            keep[m] = True
            stack.append((a, m))
            stack.append((m, b))
    return pts[keep]


def _densify(uv: FloatArray, step: float = 1.0) -> tuple[FloatArray, FloatArray]:
    d = np.hypot(*np.diff(uv, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(d)])
    if s[-1] <= 0:
        return uv[:1], np.zeros(1)
    q = np.arange(0.0, s[-1] + 1e-9, step)
    return np.stack([np.interp(q, s, uv[:, 0]), np.interp(q, s, uv[:, 1])], axis=-1), q


def _near_frame_prefix(
    uv: FloatArray, q: FloatArray, w: int, h: int
) -> tuple[FloatArray, FloatArray]:
    """Leading part of a probe extension that stays near the frame (farther is never needed)."""
    pad = 0.4 * max(w, h)
    ok = (uv[:, 0] >= -pad) & (uv[:, 0] <= w + pad) & (uv[:, 1] >= -pad) & (uv[:, 1] <= h + pad)
    n = int(np.argmin(ok)) if not ok.all() else len(ok)
    n = max(n, 1)
    return uv[:n], q[:n]


def make_scanlines(scene: Scene, min_len_frac: float = 0.17) -> list[SynthScanline]:
    """One scanline per usable path.

    Parameters
    ----------
    scene : Scene
        The scene.
    min_len_frac : float
        Minimum scanline length as a fraction of the image height.

    Returns
    -------
    list of SynthScanline
    """
    cam = scene.camera
    w, h = cam.width, cam.height
    margin = 3.0
    px_per_m_min = 1.7 * w / 1280.0
    px_per_m_max = 60.0 * w / 1280.0
    lane_px_min = 11.0 * w / 1280.0
    out: list[SynthScanline] = []
    for pi, path in enumerate(scene.paths):
        s = np.arange(0.0, path.exit_s, 0.25)
        xy = path.at(s)
        pts = np.concatenate([xy, np.zeros((len(s), 1))], axis=1)
        uv, depth = cam.project(pts)
        inside = (
            (depth > 1.0)
            & (uv[:, 0] >= margin)
            & (uv[:, 0] <= w - 1 - margin)
            & (uv[:, 1] >= margin)
            & (uv[:, 1] <= h - 1 - margin)
        )
        step_px = np.zeros(len(s))
        step_px[1:] = np.hypot(*np.diff(uv, axis=0).T) / 0.25
        step_px[0] = step_px[1] if len(s) > 1 else 0
        # not where the view is so stretched that a vehicle moves tens of pixels per frame
        inside &= (step_px >= px_per_m_min) & (step_px <= px_per_m_max)
        # nor where the lane is too narrow in the image to tell it from its neighbours
        tang = np.gradient(xy, axis=0)
        nrm = np.stack([-tang[:, 1], tang[:, 0]], axis=1) / np.maximum(
            np.linalg.norm(tang, axis=1, keepdims=True), 1e-9
        )
        half = 0.5 * path.lane_width * nrm
        uv_l, _ = cam.project(np.concatenate([xy + half, np.zeros((len(s), 1))], axis=1))
        uv_r, _ = cam.project(np.concatenate([xy - half, np.zeros((len(s), 1))], axis=1))
        inside &= np.hypot(*(uv_l - uv_r).T) >= lane_px_min
        # longest run of usable samples
        best = (0, -1)
        i = 0
        while i < len(s):
            if not inside[i]:
                i += 1
                continue
            j = i
            while j + 1 < len(s) and inside[j + 1]:
                j += 1
            if j - i > best[1] - best[0]:
                best = (i, j)
            i = j + 1
        a, b = best
        if b <= a:
            continue
        run = uv[a : b + 1]
        if float(np.hypot(*np.diff(run, axis=0).T).sum()) < min_len_frac * h:
            continue
        simp = np.rint(_simplify(run, 0.6))
        keep = np.concatenate([[True], np.any(np.diff(simp, axis=0) != 0, axis=1)])
        simp = simp[keep]
        if len(simp) < 2:
            continue
        ap = scene.approaches[path.approach]
        movement = f"{COMPASS[ap.compass]} {MOVEMENT_NAMES[path.movement]}"
        n_same = sum(
            1 for p in scene.paths if p.approach == path.approach and p.movement == path.movement
        )
        if n_same > 1:
            movement += f" (lane {path.lane} from the median)"
        sl = make_scanline(path.id, simp, movement, (w, h))
        # probe points: extension before, the scanline pixels, extension after
        pix = sl.pixels().astype(np.float64)
        arc = sl.arclength()
        length = float(arc[-1])
        s0, s1 = float(s[a]), float(s[b])
        sb = np.arange(max(0.0, s0 - EXTEND_BEFORE_M), s0, 0.25)
        sa = np.arange(s1 + 0.25, min(path.length, s1 + EXTEND_AFTER_M), 0.25)
        probes_uv = [pix]
        probes_s = [arc]
        if sb.size:
            ppb = np.concatenate([path.at(sb), np.zeros((sb.size, 1))], axis=1)
            uvb, db = cam.project(ppb)
            okb = db > 0.5
            uvb = uvb[okb]
            if len(uvb) > 1:
                line = np.concatenate([pix[:1], uvb[::-1]], axis=0)
                dense, q = _densify(line)
                dense, q = _near_frame_prefix(dense, q, w, h)
                probes_uv.insert(0, dense[1:][::-1])
                probes_s.insert(0, -q[1:][::-1])
        if sa.size:
            ppa = np.concatenate([path.at(sa), np.zeros((sa.size, 1))], axis=1)
            uva, da = cam.project(ppa)
            uva = uva[da > 0.5]
            if len(uva) > 1:
                line = np.concatenate([pix[-1:], uva], axis=0)
                dense, q = _densify(line)
                dense, q = _near_frame_prefix(dense, q, w, h)
                probes_uv.append(dense[1:])
                probes_s.append(length + q[1:])
        out.append(
            SynthScanline(
                scanline=sl,
                path=pi,
                s_range=(s0, s1),
                probe_uv=np.concatenate(probes_uv, axis=0),
                probe_s=np.concatenate(probes_s),
            )
        )
    return out


@dataclass
class TruthTable:
    """Per-frame truth rows (column arrays) and per-vehicle events.

    Attributes
    ----------
    rows : dict of str to ndarray
        ``vehicle_id, scanline_id, frame, time_s, s_px, s_px_ground, u, v, x, y`` (local
        metres for x, y; add the origin for CRS coordinates).
    events : list of dict
        ``vehicle_id, scanline_id, entry_time_s, exit_time_s`` (``None`` when not in the clip).
    """

    rows: dict[str, npt.NDArray[np.generic]]
    events: list[dict[str, object]]


_BOX_EDGES = tuple((i, i | b) for i in range(8) for b in (1, 2, 4) if not i & b)


def _project_clipped(pc: FloatArray, k: FloatArray, znear: float = 0.3) -> FloatArray | None:
    """Project the corners of a box (camera frame, (8, 3)) clipped to ``z >= znear``."""
    keep = pc[:, 2] >= znear
    pts = [pc[keep]]
    for i, j in _BOX_EDGES:
        if keep[i] != keep[j]:
            a, b = pc[i], pc[j]
            t = (znear - a[2]) / (b[2] - a[2])
            pts.append((a + t * (b - a))[None, :])
    allp = np.concatenate(pts, axis=0)
    if allp.shape[0] < 3:
        return None
    u = k[0, 0] * allp[:, 0] / allp[:, 2] + k[0, 1] * allp[:, 1] / allp[:, 2] + k[0, 2]
    v = k[1, 1] * allp[:, 1] / allp[:, 2] + k[1, 2]
    return np.stack([u, v], axis=-1)


def _leading_edge(
    pc: FloatArray, k: FloatArray, probe_uv: FloatArray, probe_s: FloatArray
) -> FloatArray:
    """Farthest probe arclength covered by the projected boxes, per frame.

    Parameters
    ----------
    pc : ndarray, shape (F, n_boxes, 8, 3)
        Box corners in camera coordinates per frame (clipped at the near plane when needed).
    k : ndarray, shape (3, 3)
        Intrinsics.
    probe_uv, probe_s : ndarray
        Probe points and their arclength.

    Returns
    -------
    ndarray, shape (F,)
        NaN where no probe point is covered.
    """
    nf, nb = pc.shape[:2]
    out = np.full(nf, np.nan)
    pu = np.rint(probe_uv[:, 0]).astype(np.int64)
    pv = np.rint(probe_uv[:, 1]).astype(np.int64)
    bx0, bx1 = int(pu.min()) - 1, int(pu.max()) + 2
    by0, by1 = int(pv.min()) - 1, int(pv.max()) + 2
    clipped = np.any(pc[..., 2] < 0.3, axis=(1, 2))
    z = np.where(clipped[:, None, None], 1.0, pc[..., 2])
    uv_all = np.stack(
        [
            k[0, 0] * pc[..., 0] / z + k[0, 1] * pc[..., 1] / z + k[0, 2],
            k[1, 1] * pc[..., 1] / z + k[1, 2],
        ],
        axis=-1,
    )
    flat = uv_all.reshape(nf, -1, 2)
    lo, hi = flat.min(axis=1), flat.max(axis=1)
    cand = clipped | ((hi[:, 0] >= bx0) & (lo[:, 0] < bx1) & (hi[:, 1] >= by0) & (lo[:, 1] < by1))
    for f in np.flatnonzero(cand):
        if clipped[f]:
            boxes = [
                b for b in (_project_clipped(pc[f, bi], k) for bi in range(nb)) if b is not None
            ]
            if not boxes:
                continue
            pts = np.clip(np.concatenate(boxes, axis=0), -1e6, 1e6)
            flo, fhi = pts.min(axis=0), pts.max(axis=0)
        else:
            boxes = [uv_all[f, bi] for bi in range(nb)]
            flo, fhi = lo[f], hi[f]
        x0 = max(bx0, int(np.floor(flo[0])) - 1)
        y0 = max(by0, int(np.floor(flo[1])) - 1)
        x1 = min(bx1, int(np.ceil(fhi[0])) + 2)
        y1 = min(by1, int(np.ceil(fhi[1])) + 2)
        if x1 <= x0 or y1 <= y0:
            continue
        sel = np.flatnonzero((pu >= x0) & (pu < x1) & (pv >= y0) & (pv < y1))
        if sel.size == 0:
            continue
        px = pu[sel].astype(np.float64)
        py = pv[sel].astype(np.float64)
        hit = np.zeros(sel.size, dtype=bool)
        for uvb in boxes:
            hull = (
                cv2.convexHull(np.clip(uvb, -1e6, 1e6).astype(np.float32))
                .reshape(-1, 2)
                .astype(np.float64)
            )
            d = np.concatenate([hull[1:], hull[:1]]) - hull
            tol = 0.5 * np.hypot(d[:, 0:1], d[:, 1:2])
            cross = d[:, 0:1] * (py[None, :] - hull[:, 1:2]) - d[:, 1:2] * (
                px[None, :] - hull[:, 0:1]
            )
            hit |= (cross >= -tol).all(axis=0) | (cross <= tol).all(axis=0)
        if hit.any():
            out[f] = float(probe_s[sel[hit]].max())
    return out


def _crossing_time(times: FloatArray, sv: FloatArray, level: float) -> float | None:
    """First time ``sv`` reaches ``level`` from below, linearly interpolated."""
    ok = np.isfinite(sv)
    above = ok & (sv >= level)
    if not above.any():
        return None
    i = int(np.argmax(above))
    if i == 0:
        return None
    if not ok[i - 1]:
        return float(times[i])
    s0, s1 = sv[i - 1], sv[i]
    if s1 <= s0:
        return float(times[i])
    return float(times[i - 1] + (level - s0) / (s1 - s0) * (times[i] - times[i - 1]))


def compute_truth(scene: Scene, traffic: Traffic, scanlines: list[SynthScanline]) -> TruthTable:
    """Ground truth of every vehicle along its own path's scanline.

    Parameters
    ----------
    scene, traffic : Scene, Traffic
    scanlines : list of SynthScanline

    Returns
    -------
    TruthTable
    """
    cam = scene.camera
    fps = traffic.fps
    front, heading = trajectory_poses(scene, traffic)
    par, _ = box_parameters(traffic.vehicles)
    by_path = {sl.path: sl for sl in scanlines}
    cols: dict[str, list[npt.NDArray[np.generic]]] = {k: [] for k in TRUTH_COLUMNS}
    events: list[dict[str, object]] = []
    trees: dict[str, cKDTree] = {}
    for vi, spec in enumerate(traffic.vehicles):
        ssl = by_path.get(spec.path)
        if ssl is None:
            continue
        sf = traffic.s[vi]
        s0, s1 = ssl.s_range
        frames = np.flatnonzero(
            np.isfinite(sf)
            & (sf >= s0 - EXTEND_BEFORE_M)
            & (sf - spec.length <= s1 + EXTEND_AFTER_M)
        )
        if frames.size == 0:
            continue
        corners = batch_corners(
            front[vi, frames], heading[vi, frames], par[vi][None].repeat(frames.size, 0)
        )
        nf = frames.size
        pc = ((corners.reshape(nf, -1, 3) - cam.C) @ cam.R.T).reshape(nf, -1, 8, 3)
        gpt = np.concatenate([front[vi, frames], np.zeros((nf, 1))], axis=1)
        guv, _ = cam.project(gpt)
        tree = trees.get(ssl.scanline.id)
        if tree is None:
            tree = trees[ssl.scanline.id] = cKDTree(ssl.probe_uv)
        _, near = tree.query(guv)
        s_ground = ssl.probe_s[np.asarray(near, dtype=np.int64)]
        s_lead = _leading_edge(pc, cam.K, ssl.probe_uv, ssl.probe_s)
        times = frames / fps
        length = ssl.length_px
        # the sequence must be contiguous in frames for interpolation
        full_t = np.arange(traffic.n_frames) / fps
        full_s = np.full(traffic.n_frames, np.nan)
        full_s[frames] = s_lead
        entry = _crossing_time(full_t, full_s, 0.0)
        exit_ = _crossing_time(full_t, full_s, length)
        on = np.isfinite(s_lead) & (s_lead >= 0.0) & (s_lead <= length)
        if on.any():
            m = int(on.sum())
            cols["vehicle_id"].append(np.full(m, spec.id, dtype=np.int64))
            cols["scanline_id"].append(np.full(m, ssl.scanline.id, dtype=object))
            cols["frame"].append(frames[on].astype(np.int64))
            cols["time_s"].append(times[on])
            cols["s_px"].append(s_lead[on])
            cols["s_px_ground"].append(s_ground[on])
            cols["u"].append(guv[on, 0])
            cols["v"].append(guv[on, 1])
            cols["x"].append(front[vi, frames[on], 0])
            cols["y"].append(front[vi, frames[on], 1])
        if on.any() or entry is not None or exit_ is not None:
            events.append(
                {
                    "vehicle_id": spec.id,
                    "scanline_id": ssl.scanline.id,
                    "entry_time_s": entry,
                    "exit_time_s": exit_,
                }
            )
    rows: dict[str, npt.NDArray[np.generic]] = {}
    for key, parts in cols.items():
        if parts:
            rows[key] = np.concatenate(parts)
        else:
            rows[key] = np.zeros(0, dtype=object if key == "scanline_id" else np.float64)
    if rows["frame"].size:
        order = np.lexsort((rows["vehicle_id"].astype(np.int64), rows["frame"].astype(np.int64)))
        rows = {k: v[order] for k, v in rows.items()}
    return TruthTable(rows=rows, events=events)
