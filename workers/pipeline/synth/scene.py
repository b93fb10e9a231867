"""Random intersection layout: roads, lanes, movement paths, signal plan, camera, sun.

Everything is built from one ``numpy.random.Generator`` so a seed fixes the whole scene.
Geometry is first laid out in a *road frame* (main road along ``+y``, cross street along
``+x``, intersection centre at the origin) and then rotated by ``bearing`` into the local
metric frame (``x`` east, ``y`` north).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from pipeline.synth.camera import Camera, look_camera

FloatArray = npt.NDArray[np.float64]

#: approach headings in the road frame, degrees counter-clockwise from road ``+y``
APPROACH_ANGLES = {"A0": 0.0, "A1": 90.0, "A2": 180.0, "A3": 270.0}
UPSTREAM_M = 320.0
DOWNSTREAM_M = 260.0
CROSSWALK_GAP_M = 1.0
CROSSWALK_W_M = 3.0
STOP_BACK_M = 1.2
MOVEMENT_NAMES = {"L": "left", "T": "through", "R": "right"}
COMPASS = {"NB": "northbound", "EB": "eastbound", "SB": "southbound", "WB": "westbound"}


def rot2(angle_rad: float) -> FloatArray:
    """2-D counter-clockwise rotation matrix."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[c, -s], [s, c]])


@dataclass(frozen=True)
class Approach:
    """One approach (arm entry) of the intersection.

    Attributes
    ----------
    key : str
        ``A0`` (main road, heading road ``+y``), ``A1`` (cross, heading ``-x``), ``A2`` (main,
        ``-y``), ``A3`` (cross, ``+x``).
    angle_deg : float
        Heading in the road frame, counter-clockwise from road ``+y``.
    compass : str
        ``NB``/``EB``/``SB``/``WB`` from the true heading in the local frame.
    n_left, n_through, n_right : int
        Exclusive lanes per movement, from the median outwards.
    half_width : float
        Half width of its own road (median axis to curb), metres.
    cross_half_width : float
        Half width of the crossing road.
    median : float
        Width of its own road's painted median.
    main : bool
        Whether it is on the main road.
    """

    key: str
    angle_deg: float
    compass: str
    n_left: int
    n_through: int
    n_right: int
    half_width: float
    cross_half_width: float
    median: float
    main: bool

    @property
    def n_lanes(self) -> int:
        """Number of approach lanes."""
        return self.n_left + self.n_through + self.n_right

    @property
    def y_stop(self) -> float:
        """Stop line position in the approach frame (traffic heads ``+y``)."""
        return -(self.cross_half_width + CROSSWALK_GAP_M + CROSSWALK_W_M + STOP_BACK_M)

    def to_road(self, pts: FloatArray) -> FloatArray:
        """Approach frame -> road frame."""
        return np.asarray(pts @ rot2(math.radians(self.angle_deg)).T)


@dataclass
class Path:
    """A lane-and-movement path followed by vehicles (dense polyline on the ground).

    Attributes
    ----------
    id : str
        E.g. ``NB-T1`` (compass, movement, lane number from the median).
    approach : str
        Approach key.
    movement : str
        ``L``, ``T`` or ``R``.
    lane : int
        Lane number from the median within the movement (1-based).
    xy : ndarray, shape (M, 2)
        Dense centre line in the local frame.
    s : ndarray, shape (M,)
        Arclength of ``xy`` in metres.
    stop_s : float
        Arclength of the stop line.
    turn_s : tuple of float
        Arclength of the start and end of the turning arc (equal for through paths).
    radius : float
        Turn radius (``inf`` for through).
    exit_s : float
        Arclength where the path leaves the intersection (before it merges into a receiving
        lane); scanlines end there.
    group : str
        Signal group (``main-left``, ``main-through``, ``cross-left``, ``cross-through``).
    lane_width : float
        Lane width.
    """

    id: str
    approach: str
    movement: str
    lane: int
    xy: FloatArray
    s: FloatArray
    stop_s: float
    turn_s: tuple[float, float]
    radius: float
    exit_s: float
    group: str
    lane_width: float

    @property
    def length(self) -> float:
        """Total length in metres."""
        return float(self.s[-1])

    def at(self, s: FloatArray) -> FloatArray:
        """Interpolated positions ``(..., 2)`` at arclengths ``s`` (clamped to the path)."""
        s = np.asarray(s, dtype=np.float64)
        x = np.interp(s, self.s, self.xy[:, 0])
        y = np.interp(s, self.s, self.xy[:, 1])
        return np.stack([x, y], axis=-1)


@dataclass(frozen=True)
class Phase:
    """One signal phase: groups with green, then yellow and all-red."""

    name: str
    groups: tuple[str, ...]
    green: float
    yellow: float
    all_red: float


@dataclass(frozen=True)
class SignalPlan:
    """Fixed-time signal plan.

    ``state(group, t)`` is ``"G"``, ``"Y"`` or ``"R"``.
    """

    phases: tuple[Phase, ...]
    offset: float

    @property
    def cycle(self) -> float:
        """Cycle length in seconds."""
        return float(sum(p.green + p.yellow + p.all_red for p in self.phases))

    def state(self, group: str, t: float) -> str:
        """Signal state of a group at time ``t`` (seconds from clip start)."""
        tc = (t + self.offset) % self.cycle
        for p in self.phases:
            dur = p.green + p.yellow + p.all_red
            if tc < dur:
                if group in p.groups:
                    if tc < p.green:
                        return "G"
                    if tc < p.green + p.yellow:
                        return "Y"
                return "R"
            tc -= dur
        return "R"


@dataclass(frozen=True)
class StaticBox:
    """A static box-shaped object (pole, mast arm, signal head, sign, building).

    Attributes
    ----------
    corners : ndarray, shape (8, 3)
        Local corners (see :func:`box_corners` ordering).
    color : tuple of float
        BGR base colour 0..255.
    kind : str
        ``pole``, ``arm``, ``head``, ``sign``, ``lum`` or ``building``.
    signal : tuple of (str, str) or None
        ``(group, facing)`` for a signal head.
    """

    corners: FloatArray
    color: tuple[float, float, float]
    kind: str
    signal: tuple[str, str] | None = None


@dataclass
class Scene:
    """The full static scene."""

    seed: int
    width: int
    height: int
    fps: float
    bearing: float
    lane_width: float
    main_half: float
    cross_half: float
    main_median: float
    cross_median: float
    sidewalk: float
    corner_r: float
    approaches: dict[str, Approach]
    paths: list[Path]
    plan: SignalPlan
    camera: Camera
    camera_params: dict[str, float]
    sun: FloatArray
    sun_params: dict[str, float]
    statics: list[StaticBox] = field(default_factory=list)
    buildings: list[StaticBox] = field(default_factory=list)
    palette: dict[str, tuple[float, float, float]] = field(default_factory=dict)

    def road_to_local(self, pts: FloatArray) -> FloatArray:
        """Road frame -> local frame (2-D)."""
        return np.asarray(np.asarray(pts, dtype=np.float64) @ rot2(self.bearing).T)

    def local_to_road(self, pts: FloatArray) -> FloatArray:
        """Local frame -> road frame (2-D)."""
        return np.asarray(np.asarray(pts, dtype=np.float64) @ rot2(self.bearing))


def box_corners(
    front: FloatArray,
    heading: FloatArray,
    back0: float,
    back1: float,
    width: float,
    z0: float,
    z1: float,
) -> FloatArray:
    """Corners of an oriented box.

    Parameters
    ----------
    front : ndarray, shape (..., 2)
        Reference point (front centre on the ground).
    heading : ndarray, shape (..., 2)
        Unit forward direction.
    back0, back1 : float
        Box spans ``back0..back1`` metres behind ``front`` (``back0 < back1``).
    width : float
        Box width.
    z0, z1 : float
        Bottom and top heights.

    Returns
    -------
    ndarray, shape (..., 8, 3)
        Corner ``i`` has bit 0 = back (1) / front (0), bit 1 = left (1) / right (0),
        bit 2 = top (1) / bottom (0).
    """
    front = np.asarray(front, dtype=np.float64)
    h = np.asarray(heading, dtype=np.float64)
    left = np.stack([-h[..., 1], h[..., 0]], axis=-1)
    out = np.empty((*front.shape[:-1], 8, 3))
    for i in range(8):
        b = back1 if i & 1 else back0
        side = 0.5 * width if i & 2 else -0.5 * width
        z = z1 if i & 4 else z0
        out[..., i, :2] = front - h * b + left * side
        out[..., i, 2] = z
    return out


#: faces of a box as corner index quads (outward normals), with names
BOX_FACES: tuple[tuple[str, tuple[int, int, int, int]], ...] = (
    ("front", (0, 2, 6, 4)),
    ("back", (1, 5, 7, 3)),
    ("right", (0, 4, 5, 1)),
    ("left", (2, 3, 7, 6)),
    ("top", (4, 6, 7, 5)),
)


def _compass(vec: FloatArray) -> str:
    ang = math.degrees(math.atan2(vec[0], vec[1])) % 360.0
    return ("NB", "EB", "SB", "WB")[int(((ang + 45.0) % 360.0) // 90.0)]


def _arc(center: FloatArray, radius: float, a0: float, a1: float, step: float) -> FloatArray:
    n = max(4, math.ceil(abs(a1 - a0) * radius / step))
    ang = np.linspace(a0, a1, n + 1)
    return np.stack([center[0] + radius * np.cos(ang), center[1] + radius * np.sin(ang)], axis=-1)


def _line(p0: FloatArray, p1: FloatArray, step: float) -> FloatArray:
    d = float(np.hypot(*(p1 - p0)))
    n = max(1, math.ceil(d / step))
    t = np.linspace(0.0, 1.0, n + 1)[:, None]
    return np.asarray(p0 + (p1 - p0) * t)


def _concat(parts: list[FloatArray]) -> FloatArray:
    out = [parts[0]]
    for p in parts[1:]:
        out.append(p[1:])
    return np.concatenate(out, axis=0)


def _arclen(xy: FloatArray) -> FloatArray:
    d = np.hypot(*np.diff(xy, axis=0).T)
    return np.concatenate([[0.0], np.cumsum(d)])


def build_paths(
    approaches: dict[str, Approach], bearing: float, lane_w: float, step: float = 0.25
) -> list[Path]:
    """Build every lane/movement path of the intersection.

    Parameters
    ----------
    approaches : dict
        The four approaches by key.
    bearing : float
        Rotation road frame -> local frame, radians.
    lane_w : float
        Lane width.
    step : float
        Sampling step of the dense centre lines, metres.

    Returns
    -------
    list of Path
    """
    keys = list(APPROACH_ANGLES)
    paths: list[Path] = []
    rb = rot2(bearing)
    for key in keys:
        ap = approaches[key]
        idx = keys.index(key)
        right_dst = approaches[keys[(idx - 1) % 4]]  # heading rotated -90 deg
        left_dst = approaches[keys[(idx + 1) % 4]]  # heading rotated +90 deg
        y_stop = ap.y_stop
        med = ap.median / 2.0
        group_kind = "main" if ap.main else "cross"
        lanes: list[tuple[str, int, float]] = []
        lanes += [("L", j + 1, med + (j + 0.5) * lane_w) for j in range(ap.n_left)]
        lanes += [("T", j + 1, med + (ap.n_left + j + 0.5) * lane_w) for j in range(ap.n_through)]
        lanes += [
            ("R", j + 1, med + (ap.n_left + ap.n_through + j + 0.5) * lane_w)
            for j in range(ap.n_right)
        ]
        for mv, lane_no, x in lanes:
            start = np.array([x, -UPSTREAM_M])
            if mv == "T":
                pts = _line(start, np.array([x, DOWNSTREAM_M]), step)
                xy_a = pts
                t0 = t1 = 0.0
                radius = math.inf
                exit_y = ap.cross_half_width + 1.0
                exit_s = exit_y + UPSTREAM_M
                group = f"{group_kind}-through"
            elif mv == "L":
                dst_med = left_dst.median / 2.0
                y_dest = dst_med + (left_dst.n_left + lane_no - 1 + 0.5) * lane_w
                radius = y_dest - (y_stop + 1.0)
                y0 = y_dest - radius
                arc = _arc(np.array([x - radius, y0]), radius, 0.0, math.pi / 2.0, step)
                pre = _line(start, np.array([x, y0]), step)
                post = _line(arc[-1], np.array([-DOWNSTREAM_M, y_dest]), step)
                xy_a = _concat([pre, arc, post])
                t0 = y0 + UPSTREAM_M
                t1 = t0 + radius * math.pi / 2.0
                exit_s = t0 + radius * math.radians(66.0)
                group = f"{group_kind}-left"
            else:
                dst_med = right_dst.median / 2.0
                y_dest = -(dst_med + (right_dst.n_left + right_dst.n_through - 0.5) * lane_w)
                radius = y_dest - (y_stop + 0.5)
                y0 = y_dest - radius
                arc = _arc(np.array([x + radius, y0]), radius, math.pi, math.pi / 2.0, step)
                pre = _line(start, np.array([x, y0]), step)
                post = _line(arc[-1], np.array([DOWNSTREAM_M, y_dest]), step)
                xy_a = _concat([pre, arc, post])
                t0 = y0 + UPSTREAM_M
                t1 = t0 + radius * math.pi / 2.0
                exit_s = t0 + radius * math.radians(66.0)
                group = f"{group_kind}-through"
            xy_local = ap.to_road(xy_a) @ rb.T
            s = _arclen(xy_local)
            pid = f"{ap.compass}-{mv}{lane_no}"
            paths.append(
                Path(
                    id=pid,
                    approach=key,
                    movement=mv,
                    lane=lane_no,
                    xy=xy_local,
                    s=s,
                    stop_s=y_stop + UPSTREAM_M,
                    turn_s=(t0, t1),
                    radius=radius,
                    exit_s=exit_s,
                    group=group,
                    lane_width=lane_w,
                )
            )
    return paths


def _signal_plan(rng: np.random.Generator, approaches: dict[str, Approach]) -> SignalPlan:
    phases: list[Phase] = []
    main_left = any(approaches[k].n_left for k in ("A0", "A2"))
    cross_left = any(approaches[k].n_left for k in ("A1", "A3"))
    yellow = float(rng.choice([3.0, 3.5, 4.0]))
    all_red = float(rng.choice([1.0, 1.5, 2.0]))
    if main_left:
        phases.append(
            Phase("main left", ("main-left",), float(rng.uniform(8, 13)), yellow, all_red)
        )
    phases.append(
        Phase("main through/right", ("main-through",), float(rng.uniform(20, 30)), yellow, all_red)
    )
    if cross_left:
        phases.append(
            Phase("cross left", ("cross-left",), float(rng.uniform(7, 10)), yellow, all_red)
        )
    phases.append(
        Phase(
            "cross through/right", ("cross-through",), float(rng.uniform(14, 22)), yellow, all_red
        )
    )
    plan = SignalPlan(tuple(phases), 0.0)
    return SignalPlan(tuple(phases), float(rng.uniform(0, plan.cycle)))


def _sample_camera(
    rng: np.random.Generator,
    main_half: float,
    cross_half: float,
    y_stop_near: float,
    bearing: float,
    width: int,
    height: int,
) -> tuple[Camera, dict[str, float]]:
    rb = rot2(bearing)
    for _ in range(500):
        h = float(rng.uniform(8.0, 15.0))
        tilt = math.radians(float(rng.uniform(20.0, 40.0)))
        hfov = math.radians(float(rng.uniform(58.0, 80.0)))
        vfov = 2.0 * math.atan(math.tan(hfov / 2.0) * height / width)
        d_bot = h / math.tan(tilt + vfov / 2.0)
        y_t = float(rng.uniform(y_stop_near - 8.0, 0.6 * cross_half))
        y_cam = y_t - h / math.tan(tilt)
        if y_cam > -(cross_half + 4.0):
            continue
        if y_stop_near - (y_cam + d_bot) < 6.0:
            continue
        top_ang = tilt - vfov / 2.0
        far_need = (-y_stop_near + 30.0) - y_cam  # 30 m of the far approach behind its stop line
        if top_ang > 0 and h / math.tan(top_ang) < far_need:
            continue
        x_cam = float(rng.uniform(-(main_half + 2.5), main_half + 2.5))
        x_t = float(rng.uniform(-0.5, 0.5)) * main_half
        yaw_road = math.atan2(y_t - y_cam, x_t - x_cam)
        pos = np.array([*(rb @ np.array([x_cam, y_cam])), h])
        heading = yaw_road + bearing
        roll = math.radians(float(rng.normal(0.0, 0.6)))
        cam = look_camera(
            pos,
            heading,
            tilt,
            roll,
            hfov,
            width,
            height,
            (float(rng.normal(0, 0.01 * width)), float(rng.normal(0, 0.01 * height))),
        )
        params = {
            "height_m": h,
            "tilt_deg": math.degrees(tilt),
            "heading_deg_ccw_from_east": math.degrees(heading) % 360.0,
            "roll_deg": math.degrees(roll),
            "hfov_deg": math.degrees(hfov),
        }
        return cam, params
    raise RuntimeError("could not place a camera for this layout")


def _pole_boxes(
    rng: np.random.Generator,
    approaches: dict[str, Approach],
    rb: FloatArray,
    lane_w: float,
    sidewalk: float,
) -> list[StaticBox]:
    """Signal poles with mast arms and heads, street lights and sign posts."""
    out: list[StaticBox] = []
    pole_col = tuple(float(c) for c in rng.choice([[95, 95, 92], [60, 70, 72], [150, 150, 145]]))

    def add_box(
        center_road: FloatArray,
        size: tuple[float, float],
        z0: float,
        z1: float,
        ang: float,
        color: tuple[float, ...],
        kind: str,
        signal: tuple[str, str] | None = None,
    ) -> None:
        h = np.array([math.cos(ang), math.sin(ang)])
        front = center_road + h * size[0] / 2.0
        c = box_corners(front @ rb.T, h @ rb.T, 0.0, size[0], size[1], z0, z1)
        out.append(StaticBox(c, (float(color[0]), float(color[1]), float(color[2])), kind, signal))

    for key, ang_deg in APPROACH_ANGLES.items():
        ap = approaches[key]
        r = rot2(math.radians(ang_deg))
        # far-side, right corner pole in the approach frame
        base = np.array([ap.half_width + 1.0, ap.cross_half_width + 1.2])
        pole_h = float(rng.uniform(6.5, 8.0))
        add_box(r @ base, (0.32, 0.32), 0.0, pole_h, 0.0, pole_col, "pole")
        arm_z = float(rng.uniform(5.6, 6.3))
        x_end = ap.median / 2.0 + 0.3
        xs = np.arange(base[0], x_end, -2.5)
        for xa in xs:
            xb = max(x_end, xa - 2.5)
            mid = np.array([(xa + xb) / 2.0, base[1]])
            add_box(
                r @ mid,
                (xa - xb, 0.16),
                arm_z,
                arm_z + 0.16,
                math.radians(ang_deg),
                pole_col,
                "arm",
            )
        med = ap.median / 2.0
        movs = ["L"] * ap.n_left + ["T"] * ap.n_through + ["R"] * ap.n_right
        kind = "main" if ap.main else "cross"
        for j, mv in enumerate(movs):
            xl = med + (j + 0.5) * lane_w
            if xl > base[0] - 0.5:
                continue
            group = f"{kind}-left" if mv == "L" else f"{kind}-through"
            c = np.array([xl, base[1]])
            add_box(
                r @ c,
                (0.36, 0.30),
                arm_z - 1.05,
                arm_z - 0.02,
                math.radians(ang_deg + 90.0),
                (30.0, 35.0, 30.0) if rng.random() < 0.7 else (20.0, 120.0, 140.0),
                "head",
                (group, key),
            )
        # a pedestal signal and a sign on the near-side right corner
        near = np.array([ap.half_width + 0.8, -(ap.cross_half_width + 1.5)])
        add_box(r @ near, (0.14, 0.14), 0.0, 2.6, 0.0, pole_col, "pole")
        add_box(
            r @ (near + np.array([0.0, 0.1])),
            (0.7, 0.06),
            1.8,
            2.55,
            math.radians(ang_deg + 90.0),
            (235.0, 235.0, 235.0) if rng.random() < 0.5 else (40.0, 40.0, 200.0),
            "sign",
        )
    # street lights along the main road
    for side in (-1.0, 1.0):
        y = -float(rng.uniform(30.0, 45.0))
        while y > -130.0:
            x = side * (approaches["A0"].half_width + 0.7)
            if abs(y) > approaches["A0"].cross_half_width + sidewalk + 2:
                add_box(np.array([x, y]), (0.22, 0.22), 0.0, 9.0, 0.0, pole_col, "pole")
                xa = x - side * 2.2
                add_box(np.array([(x + xa) / 2.0, y]), (2.2, 0.12), 8.8, 8.95, 0.0, pole_col, "arm")
                add_box(np.array([xa, y]), (0.7, 0.35), 8.65, 8.85, 0.0, (70.0, 70.0, 70.0), "lum")
            y -= float(rng.uniform(28.0, 40.0))
        y = float(rng.uniform(35.0, 55.0))
        while y < 150.0:
            x = side * (approaches["A0"].half_width + 0.7)
            add_box(np.array([x, y]), (0.22, 0.22), 0.0, 9.0, 0.0, pole_col, "pole")
            y += float(rng.uniform(28.0, 40.0))
    return out


def _buildings(
    rng: np.random.Generator,
    main_half: float,
    cross_half: float,
    sidewalk: float,
    rb: FloatArray,
    y_cam: float,
) -> list[StaticBox]:
    """Buildings on the corners beyond the cross street and along the far ends."""
    out: list[StaticBox] = []
    for sx in (-1.0, 1.0):
        y = cross_half + sidewalk + float(rng.uniform(3.0, 9.0))
        while y < 260.0:
            depth = float(rng.uniform(15.0, 40.0))
            length = float(rng.uniform(18.0, 45.0))
            x0 = main_half + sidewalk + float(rng.uniform(2.5, 10.0))
            hgt = float(rng.uniform(7.0, 28.0))
            center = np.array([sx * (x0 + depth / 2.0), y + length / 2.0])
            h = np.array([0.0, 1.0])
            c = box_corners(
                (center + h * length / 2.0) @ rb.T, h @ rb.T, 0.0, length, depth, 0.0, hgt
            )
            tone = float(rng.uniform(90, 200))
            tint = rng.uniform(-25, 25, size=3)
            col = (tone + tint[0], tone + tint[1] * 0.6, tone + tint[2])
            out.append(StaticBox(c, (float(col[0]), float(col[1]), float(col[2])), "building"))
            y += length + float(rng.uniform(1.0, 12.0))
        # three draws kept so that a seed keeps its scene across versions
        rng.uniform(3.0, 8.0, size=1)
        rng.uniform(4.0, 10.0, size=1)
        rng.uniform(20.0, 35.0, size=1)
    return out


def build_scene(seed: int, width: int, height: int, fps: float) -> Scene:
    """Draw a random intersection scene.

    Parameters
    ----------
    seed : int
        Random seed; the same seed gives the same scene.
    width, height : int
        Image size.
    fps : float
        Frame rate.

    Returns
    -------
    Scene
    """
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x51A7]))
    lane_w = float(rng.uniform(3.2, 3.7))
    bearing = float(rng.uniform(-math.pi, math.pi))
    n_main_t = int(rng.choice([1, 2, 2, 3]))
    n_cross_t = int(rng.choice([1, 1, 2]))
    main_median = float(rng.choice([0.35, 0.6, 1.2, 2.0]))
    cross_median = float(rng.choice([0.3, 0.35, 0.6]))
    lanes: dict[str, tuple[int, int, int]] = {}
    for key in ("A0", "A2"):
        nl = 1 if rng.random() < 0.85 else 0
        nt = n_main_t if rng.random() < 0.8 else max(1, n_main_t - 1)
        nr = 1 if rng.random() < 0.55 else 0
        lanes[key] = (nl, nt, nr)
    lanes["A0"] = (1, *lanes["A0"][1:])  # the near approach always has a left-turn movement
    cross_left = rng.random() < 0.35
    for key in ("A1", "A3"):
        nl = 1 if cross_left else 0
        nt = n_cross_t
        nr = 1 if rng.random() < 0.35 else 0
        lanes[key] = (nl, nt, nr)
    shoulder = float(rng.uniform(0.3, 1.2))
    main_half = main_median / 2.0 + max(sum(lanes["A0"]), sum(lanes["A2"])) * lane_w + shoulder
    cross_half = (
        cross_median / 2.0 + max(sum(lanes["A1"]), sum(lanes["A3"])) * lane_w + shoulder * 0.7
    )
    # destination lanes of turns must exist: a turn lands in the outer/inner through lanes
    rb = rot2(bearing)
    approaches: dict[str, Approach] = {}
    for key, ang in APPROACH_ANGLES.items():
        main = key in ("A0", "A2")
        heading_road = rot2(math.radians(ang)) @ np.array([0.0, 1.0])
        compass = _compass(rb @ heading_road)
        nl, nt, nr = lanes[key]
        approaches[key] = Approach(
            key=key,
            angle_deg=ang,
            compass=compass,
            n_left=nl,
            n_through=nt,
            n_right=nr,
            half_width=main_half if main else cross_half,
            cross_half_width=cross_half if main else main_half,
            median=main_median if main else cross_median,
            main=main,
        )
    paths = build_paths(approaches, bearing, lane_w)
    plan = _signal_plan(rng, approaches)
    sidewalk = float(rng.uniform(2.5, 4.5))
    corner_r = float(rng.uniform(4.0, 9.0))
    cam, cam_params = _sample_camera(
        rng, main_half, cross_half, approaches["A0"].y_stop, bearing, width, height
    )
    sun_az = float(rng.uniform(0, 2 * math.pi))
    sun_el = math.radians(float(rng.uniform(30.0, 65.0)))
    sun = np.array(
        [math.cos(sun_el) * math.cos(sun_az), math.cos(sun_el) * math.sin(sun_az), math.sin(sun_el)]
    )
    statics = _pole_boxes(rng, approaches, rb, lane_w, sidewalk)
    y_cam_road = float((rb.T @ cam.C[:2])[1])
    buildings = _buildings(rng, main_half, cross_half, sidewalk, rb, y_cam_road)
    asphalt = float(rng.uniform(78, 118))
    tint = rng.uniform(-6, 6, size=3)
    palette = {
        "asphalt": (asphalt + tint[0] + 3, asphalt + tint[1], asphalt + tint[2] - 2),
        "sidewalk": tuple(float(v) for v in rng.uniform(150, 190) + rng.uniform(-8, 8, size=3)),
        "grass": tuple(
            float(v) for v in [rng.uniform(40, 70), rng.uniform(95, 130), rng.uniform(70, 100)]
        ),
        "white": tuple(float(v) for v in rng.uniform(195, 235) + rng.uniform(-5, 5, size=3)),
        "yellow": (
            float(rng.uniform(30, 60)),
            float(rng.uniform(160, 195)),
            float(rng.uniform(200, 230)),
        ),
        "sky": (
            float(rng.uniform(200, 235)),
            float(rng.uniform(185, 215)),
            float(rng.uniform(160, 200)),
        ),
    }
    return Scene(
        seed=int(seed),
        width=width,
        height=height,
        fps=fps,
        bearing=bearing,
        lane_width=lane_w,
        main_half=main_half,
        cross_half=cross_half,
        main_median=main_median,
        cross_median=cross_median,
        sidewalk=sidewalk,
        corner_r=corner_r,
        approaches=approaches,
        paths=paths,
        plan=plan,
        camera=cam,
        camera_params=cam_params,
        sun=sun,
        sun_params={
            "azimuth_deg_ccw_from_east": math.degrees(sun_az) % 360.0,
            "elevation_deg": math.degrees(sun_el),
        },
        statics=statics,
        buildings=buildings,
        palette=palette,
    )
