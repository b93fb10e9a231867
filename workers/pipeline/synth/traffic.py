"""Vehicle population and IDM car-following through a fixed-time signal.

Vehicles arrive on every path (Poisson, per-path demand), follow their leader with the
Intelligent Driver Model, slow down for turning arcs, stop at the stop line on red (with a
yellow dilemma decision), and start from a queue with a per-driver reaction delay, which gives
stop-and-go start waves. There is no lane changing and no overtaking on a path.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from pipeline.synth.scene import Scene

FloatArray = npt.NDArray[np.float64]

#: vehicle classes: (name, probability, length range, width range, height range)
VEHICLE_TYPES: tuple[
    tuple[str, float, tuple[float, float], tuple[float, float], tuple[float, float]], ...
] = (
    ("car", 0.52, (4.2, 4.9), (1.74, 1.90), (1.38, 1.55)),
    ("suv", 0.25, (4.6, 5.1), (1.88, 2.02), (1.65, 1.85)),
    ("pickup", 0.08, (5.3, 5.9), (1.95, 2.08), (1.80, 1.95)),
    ("van", 0.08, (5.0, 6.0), (1.95, 2.10), (2.00, 2.50)),
    ("truck", 0.07, (7.5, 11.5), (2.40, 2.55), (2.90, 3.50)),
)

#: paint colours (BGR) and their weights; "grey" and "dark grey" are near asphalt
PAINTS: tuple[tuple[str, float, tuple[float, float, float]], ...] = (
    ("white", 0.21, (232, 233, 230)),
    ("black", 0.17, (24, 24, 26)),
    ("silver", 0.15, (182, 182, 176)),
    ("grey", 0.10, (118, 118, 114)),
    ("dark grey", 0.06, (72, 72, 70)),
    ("dark blue", 0.06, (92, 45, 22)),
    ("red", 0.07, (32, 30, 165)),
    ("maroon", 0.03, (35, 25, 95)),
    ("blue", 0.04, (165, 95, 40)),
    ("green", 0.03, (50, 88, 40)),
    ("beige", 0.04, (150, 178, 196)),
    ("yellow", 0.01, (25, 185, 225)),
    ("brown", 0.03, (40, 62, 92)),
)


@dataclass(frozen=True)
class VehicleSpec:
    """One vehicle and its driver.

    Attributes
    ----------
    id : int
        Vehicle id (unique in the scenario).
    path : int
        Index into ``Scene.paths``.
    kind : str
        Vehicle class.
    length, width, height : float
        Body size in metres.
    color : tuple of float
        BGR paint.
    paint : str
        Paint name.
    arrival : float
        Demand arrival time at the path start (seconds, may be negative = warm-up).
    v0, T, a, b, s0, reaction : float
        IDM desired speed, time headway, acceleration, comfortable deceleration, jam gap, and
        the start-up reaction delay.
    """

    id: int
    path: int
    kind: str
    length: float
    width: float
    height: float
    color: tuple[float, float, float]
    paint: str
    arrival: float
    v0: float
    T: float
    a: float
    b: float
    s0: float
    reaction: float


@dataclass
class Traffic:
    """Simulated motion, sampled per video frame.

    Attributes
    ----------
    vehicles : list of VehicleSpec
        Only vehicles present in at least one frame.
    s : ndarray, shape (n_vehicles, n_frames)
        Front arclength along the vehicle's path (NaN when absent).
    v, a : ndarray, shape (n_vehicles, n_frames)
        Speed (m/s) and acceleration (m/s²).
    fps : float
    n_frames : int
    """

    vehicles: list[VehicleSpec]
    s: FloatArray
    v: FloatArray
    a: FloatArray
    fps: float
    n_frames: int

    def present(self, frame: int) -> npt.NDArray[np.int64]:
        """Indices of the vehicles present in a frame."""
        return np.flatnonzero(np.isfinite(self.s[:, frame]))


def _demand(rng: np.random.Generator, movement: str, main: bool) -> float:
    if movement == "T":
        base = rng.uniform(420, 780) if main else rng.uniform(300, 600)
    elif movement == "L":
        base = rng.uniform(150, 320)
    else:
        base = rng.uniform(120, 260)
    return float(base) / 3600.0


def _sample_vehicle(
    rng: np.random.Generator, vid: int, path: int, arrival: float, allow_truck: bool
) -> VehicleSpec:
    probs = np.array([t[1] for t in VEHICLE_TYPES])
    if not allow_truck:
        probs[-1] = 0.0
    probs /= probs.sum()
    k = int(rng.choice(len(VEHICLE_TYPES), p=probs))
    name, _, lr, wr, hr = VEHICLE_TYPES[k]
    pw = np.array([p[1] for p in PAINTS])
    pi = int(rng.choice(len(PAINTS), p=pw / pw.sum()))
    base = np.array(PAINTS[pi][2], dtype=np.float64)
    if name == "truck" and rng.random() < 0.5:
        pi, base = 0, np.array(PAINTS[0][2], dtype=np.float64)
    col = np.clip(base * rng.uniform(0.92, 1.06) + rng.normal(0, 4, size=3), 5, 250)
    truck = name == "truck"
    return VehicleSpec(
        id=vid,
        path=path,
        kind=name,
        length=float(rng.uniform(*lr)),
        width=float(rng.uniform(*wr)),
        height=float(rng.uniform(*hr)),
        color=(float(col[0]), float(col[1]), float(col[2])),
        paint=PAINTS[pi][0],
        arrival=arrival,
        v0=float(rng.uniform(10.0, 13.0) if truck else rng.uniform(11.0, 15.5)),
        T=float(rng.uniform(1.0, 1.7)),
        a=float(rng.uniform(0.8, 1.2) if truck else rng.uniform(1.3, 2.3)),
        b=float(rng.uniform(1.8, 2.8)),
        s0=float(rng.uniform(1.6, 3.0)),
        reaction=float(rng.uniform(0.35, 1.3)),
    )


def simulate(
    scene: Scene, seconds: float, warmup: float = 90.0, seed: int | None = None
) -> Traffic:
    """Simulate the traffic of a scene.

    Parameters
    ----------
    scene : Scene
        The static scene (paths and signal plan).
    seconds : float
        Clip duration.
    warmup : float
        Simulated time before the first frame, so the clip starts with traffic and queues.
    seed : int, optional
        Random seed (defaults to the scene seed).

    Returns
    -------
    Traffic
    """
    rng = np.random.default_rng(
        np.random.SeedSequence([int(scene.seed if seed is None else seed), 0x7AF])
    )
    fps = scene.fps
    dt = 1.0 / fps
    n_frames = round(seconds * fps)
    n_warm = round(warmup * fps)
    t_end = n_frames / fps
    specs: list[VehicleSpec] = []
    per_path: list[list[int]] = []
    for pi, p in enumerate(scene.paths):
        main = scene.approaches[p.approach].main
        rate = _demand(rng, p.movement, main)
        t = -warmup - float(rng.exponential(1.0 / rate))
        ids: list[int] = []
        while t < t_end:
            t += max(1.4, float(rng.exponential(1.0 / rate)))
            specs.append(_sample_vehicle(rng, len(specs), pi, t, p.movement == "T"))
            ids.append(len(specs) - 1)
        per_path.append(ids)
    n = len(specs)
    length = np.array([v.length for v in specs])
    v0 = np.array([v.v0 for v in specs])
    tt = np.array([v.T for v in specs])
    acc = np.array([v.a for v in specs])
    dec = np.array([v.b for v in specs])
    s0 = np.array([v.s0 for v in specs])
    react = np.array([v.reaction for v in specs])
    path_idx = np.array([v.path for v in specs], dtype=np.int64)
    leader = np.full(n, -1, dtype=np.int64)
    for ids in per_path:
        for a_, b_ in itertools.pairwise(ids):
            leader[b_] = a_
    stop_s = np.array([scene.paths[i].stop_s for i in path_idx])
    turn0 = np.array([scene.paths[i].turn_s[0] for i in path_idx])
    turn1 = np.array([scene.paths[i].turn_s[1] for i in path_idx])
    radius = np.array([scene.paths[i].radius for i in path_idx])
    v_curve = np.where(
        np.isfinite(radius),
        np.sqrt(np.minimum(radius, 1e6) * rng.uniform(1.6, 2.4, size=n)),
        np.inf,
    )
    plen = np.array([scene.paths[i].length for i in path_idx])
    groups = [p.group for p in scene.paths]
    uniq_groups = sorted(set(groups))
    gidx = np.array([uniq_groups.index(groups[i]) for i in path_idx], dtype=np.int64)
    b_crit = rng.uniform(2.6, 4.0, size=n)

    s = np.zeros(n)
    v = np.zeros(n)
    a_rec = np.zeros(n)
    active = np.zeros(n, dtype=bool)
    done = np.zeros(n, dtype=bool)
    committed = np.zeros(n, dtype=bool)
    wait = np.zeros(n)
    next_k = [0] * len(per_path)

    out_s = np.full((n, n_frames), np.nan)
    out_v = np.full((n, n_frames), np.nan)
    out_a = np.full((n, n_frames), np.nan)
    sqrt_ab = np.sqrt(acc * dec)

    for k in range(-n_warm, n_frames):
        t = k * dt
        # --- spawn
        for pi, ids in enumerate(per_path):
            j = next_k[pi]
            if j >= len(ids):
                continue
            vid = ids[j]
            if specs[vid].arrival > t:
                continue
            ld = leader[vid]
            v_init = v0[vid]
            if ld >= 0 and active[ld]:
                gap = s[ld] - length[ld] - length[vid]
                need = s0[vid] + 0.6 * v[ld] * tt[vid] + 1.0
                if gap < need:
                    continue
                v_init = min(v0[vid], v[ld] + 0.3 * max(0.0, gap - need))
            s[vid] = length[vid]
            v[vid] = v_init
            active[vid] = True
            next_k[pi] = j + 1
        idx = np.flatnonzero(active)
        if idx.size:
            state = np.array([scene.plan.state(g, t) for g in uniq_groups])[gidx[idx]]
            si, vi = s[idx], v[idx]
            # desired speed with curve anticipation
            vc = v_curve[idx]
            dist_turn = np.maximum(turn0[idx] - si, 0.0)
            in_turn = (si >= turn0[idx]) & (si <= turn1[idx] + 2.0)
            after = si > turn1[idx] + 2.0
            v_lim = np.where(
                in_turn, vc, np.where(after, np.inf, np.sqrt(vc**2 + 2.0 * 1.6 * dist_turn))
            )
            v0e = np.minimum(v0[idx], v_lim)
            a_free = acc[idx] * (1.0 - (vi / np.maximum(v0e, 0.5)) ** 4)
            a_free = np.where(vi > v0e, -np.minimum(dec[idx], 1.5 * (vi - v0e)), a_free)
            # leader interaction
            ld = leader[idx]
            has_ld = (ld >= 0) & active[np.maximum(ld, 0)]
            lds = np.maximum(ld, 0)
            gap = np.where(has_ld, s[lds] - length[lds] - si, np.inf)
            dv = np.where(has_ld, vi - v[lds], 0.0)
            sstar = s0[idx] + np.maximum(0.0, vi * tt[idx] + vi * dv / (2.0 * sqrt_ab[idx]))
            inter_l = np.where(has_ld, (sstar / np.maximum(gap, 0.05)) ** 2, 0.0)
            # stop line
            gap_stop = stop_s[idx] - si
            before = gap_stop > -0.2
            not_green = state != "G"
            yellow = state == "Y"
            need_dec = vi**2 / (2.0 * np.maximum(gap_stop, 0.1))
            newly = yellow & before & ~committed[idx] & (need_dec > b_crit[idx])
            committed[idx[newly]] = True
            committed[idx[state == "G"]] = False
            obey = not_green & before & ~committed[idx]
            sstar_stop = 0.6 + vi * tt[idx] * 0.5 + vi**2 / (2.0 * sqrt_ab[idx])
            inter_s = np.where(obey, (sstar_stop / np.maximum(gap_stop, 0.05)) ** 2, 0.0)
            acc_cmd = a_free - acc[idx] * np.maximum(inter_l, inter_s)
            acc_cmd = np.clip(acc_cmd, -8.0, acc[idx])
            # start-up reaction delay from standstill
            stopped = vi < 0.05
            hold = stopped & (acc_cmd > 0) & (wait[idx] < react[idx])
            wait[idx] = np.where(
                stopped & (acc_cmd > 0), wait[idx] + dt, np.where(stopped, 0.0, wait[idx])
            )
            wait[idx[~stopped]] = 0.0
            acc_cmd = np.where(hold, 0.0, acc_cmd)
            v_new = np.maximum(0.0, vi + acc_cmd * dt)
            ds = np.maximum(0.0, 0.5 * (vi + v_new) * dt)
            s_new = si + ds
            # hard constraints: never into the leader, never over a red stop line
            lim = np.where(has_ld, s[lds] - length[lds] - 0.4, np.inf)
            over = s_new > lim
            s_new = np.where(over, np.maximum(si, lim), s_new)
            v_new = np.where(over, np.minimum(v_new, np.where(has_ld, v[lds], v_new)), v_new)
            red_over = obey & (s_new > stop_s[idx])
            s_new = np.where(red_over, np.maximum(si, stop_s[idx]), s_new)
            v_new = np.where(red_over, 0.0, v_new)
            a_rec[idx] = (v_new - vi) / dt
            s[idx] = s_new
            v[idx] = v_new
            gone = idx[(s_new - length[idx]) > plen[idx] - 1.0]
            active[gone] = False
            done[gone] = True
        if k >= 0:
            on = np.flatnonzero(active)
            out_s[on, k] = s[on]
            out_v[on, k] = v[on]
            out_a[on, k] = a_rec[on]
    keep = np.flatnonzero(np.isfinite(out_s).any(axis=1))
    vehicles = []
    for new_id, old in enumerate(keep):
        sp = specs[int(old)]
        vehicles.append(
            VehicleSpec(**{**sp.__dict__, "id": new_id + 1})  # ids start at 1
        )
    return Traffic(
        vehicles=vehicles, s=out_s[keep], v=out_v[keep], a=out_a[keep], fps=fps, n_frames=n_frames
    )


def vehicle_pose(
    scene: Scene, spec: VehicleSpec, s_front: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Ground front-centre point and heading of a vehicle at front arclengths ``s_front``.

    The heading is the chord from the rear axle region to the front on the path, so boxes
    follow curves smoothly.

    Returns
    -------
    front : ndarray, shape (n, 2)
    heading : ndarray, shape (n, 2)
        Unit vectors.
    """
    path = scene.paths[spec.path]
    s_front = np.asarray(s_front, dtype=np.float64)
    front = path.at(s_front)
    rear = path.at(np.maximum(s_front - spec.length, 0.0))
    d = front - rear
    nrm = np.linalg.norm(d, axis=-1, keepdims=True)
    heading = d / np.maximum(nrm, 1e-9)
    return front, heading
