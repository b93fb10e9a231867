"""Rendering of the synthetic intersection: a precomputed background and fast per-frame drawing.

The background (pavement, curbs, sidewalks, grass, lane markings, stop lines, crosswalks, turn
arrows, buildings and static shadows) is ray-cast once per pixel at 2x supersampling. Each
frame then copies it, darkens the vehicle shadows, draws vehicles, poles, mast arms, signal
heads and signs as shaded 3-D boxes in depth order (``cv2.fillConvexPoly`` per face, sub-pixel
and anti-aliased), applies a lens blur, a slow illumination drift and sensor noise. All
functions are pure: arrays in, arrays out.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from pipeline.synth.camera import Camera
from pipeline.synth.pedestrians import make_pedestrians, person_boxes
from pipeline.synth.scene import (
    APPROACH_ANGLES,
    BOX_FACES,
    CROSSWALK_GAP_M,
    CROSSWALK_W_M,
    DOWNSTREAM_M,
    UPSTREAM_M,
    Scene,
    box_corners,
    rot2,
)
from pipeline.synth.traffic import Traffic, VehicleSpec, vehicle_pose

FloatArray = npt.NDArray[np.float64]
U8Array = npt.NDArray[np.uint8]
SHIFT = 4
SCALE = float(1 << SHIFT)
STATIC_LABEL = 65535
PEDESTRIAN_LABEL = 65534

# face quads as (bottom-a, bottom-b, top-b, top-a) so sub-rectangles are easy
FACE_QUADS: dict[str, tuple[int, int, int, int]] = {
    "front": (0, 2, 6, 4),
    "back": (3, 1, 5, 7),
    "right": (1, 0, 4, 5),
    "left": (2, 3, 7, 6),
    "top": (4, 6, 7, 5),
}
FACE_NAMES = tuple(FACE_QUADS)
FACE_IDX = np.array([FACE_QUADS[n] for n in FACE_NAMES], dtype=np.int64)
_ = BOX_FACES


# ----------------------------------------------------------------------------------------------
# vehicle geometry


BoxSpec = tuple[float, float, float, float, float, str, float, float, float]


def vehicle_boxes(spec: VehicleSpec) -> list[BoxSpec]:
    """Boxes (frusta) making up a vehicle body.

    Returns
    -------
    list of (back0, back1, width, z0, z1, kind, inset_front, inset_back, inset_side)
        Metres behind the front, width, heights; ``kind`` is ``body``, ``cabin`` (glass sides),
        ``cab`` (truck cab) or ``cargo``; the top face is inset by the last three values
        (sloped windscreen, rear window and sides).
    """
    length, w, h = spec.length, spec.width, spec.height
    if spec.kind == "truck":
        cab = min(2.4, 0.3 * length)
        return [
            (0.0, cab, w * 0.98, 0.0, h * 0.82, "cab", 0.25, 0.0, 0.05),
            (cab + 0.25, length, w, 0.0, h, "cargo", 0.0, 0.0, 0.0),
        ]
    if spec.kind == "van":
        hb = 0.48 * h
        ch = h - hb
        return [
            (0.0, length, w, 0.0, hb, "body", 0.12, 0.0, 0.04),
            (0.16 * length, 0.99 * length, 0.97 * w, hb, h, "cabin", 0.45 * ch, 0.03, 0.06),
        ]
    if spec.kind == "pickup":
        hb = 0.55 * h
        ch = h - hb
        return [
            (0.0, length, w, 0.0, hb, "body", 0.10, 0.02, 0.04),
            (0.28 * length, 0.58 * length, 0.94 * w, hb, h, "cabin", 0.55 * ch, 0.05, 0.08),
        ]
    if spec.kind == "suv":
        hb = 0.55 * h
        ch = h - hb
        return [
            (0.0, length, w, 0.0, hb, "body", 0.12, 0.04, 0.04),
            (0.25 * length, 0.95 * length, 0.94 * w, hb, h, "cabin", 0.65 * ch, 0.18 * ch, 0.09),
        ]
    hb = 0.56 * h
    ch = h - hb
    return [
        (0.0, length, w, 0.0, hb, "body", 0.14, 0.06, 0.05),
        (0.28 * length, 0.82 * length, 0.92 * w, hb, h, "cabin", 0.95 * ch, 0.75 * ch, 0.12),
    ]


# ----------------------------------------------------------------------------------------------
# background


def _value_noise(rng: np.random.Generator, n: int, sigma: float) -> npt.NDArray[np.float32]:
    g = rng.standard_normal((n, n)).astype(np.float32)
    if sigma > 0:
        pad = math.ceil(4 * sigma) + 1
        big = np.pad(g, pad, mode="wrap")
        g = np.ascontiguousarray(cv2.GaussianBlur(big, (0, 0), sigma)[pad:-pad, pad:-pad])
    g /= float(g.std()) + 1e-6
    return g


def _sample_wrap(
    grid: npt.NDArray[np.float32], x: FloatArray, y: FloatArray, cell: float
) -> npt.NDArray[np.float32]:
    n = grid.shape[0]
    mx = np.mod(x / cell, n).astype(np.float32)
    my = np.mod(y / cell, n).astype(np.float32)
    return np.asarray(
        cv2.remap(grid, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP), dtype=np.float32
    )


def _clip_near(poly_cam: FloatArray, znear: float) -> FloatArray:
    """Sutherland-Hodgman clip of a camera-frame polygon against ``z >= znear``."""
    out: list[FloatArray] = []
    n = len(poly_cam)
    for i in range(n):
        a = poly_cam[i]
        b = poly_cam[(i + 1) % n]
        ina, inb = a[2] >= znear, b[2] >= znear
        if ina:
            out.append(a)
        if ina != inb:
            t = (znear - a[2]) / (b[2] - a[2])
            out.append(a + t * (b - a))
    return np.array(out) if out else np.zeros((0, 3))


def _project_poly(
    cam: Camera, poly_local: FloatArray, scale: float
) -> npt.NDArray[np.int32] | None:
    pc = cam.to_camera(poly_local)
    if np.all(pc[:, 2] < 0.3):
        return None
    if np.any(pc[:, 2] < 0.3):
        pc = _clip_near(pc, 0.3)
        if len(pc) < 3:
            return None
    k = cam.K
    u = (k[0, 0] * pc[:, 0] / pc[:, 2] + k[0, 1] * pc[:, 1] / pc[:, 2] + k[0, 2]) * scale
    v = (k[1, 1] * pc[:, 1] / pc[:, 2] + k[1, 2]) * scale
    big = 1e5
    if np.all(u < -big) or np.all(u > big) or np.all(v < -big) or np.all(v > big):
        return None
    pts = np.stack([np.clip(u, -big, big), np.clip(v, -big, big)], axis=-1)
    return np.round((pts + 0.5 * (scale - 1.0)) * SCALE).astype(np.int32)


def _rect(x0: float, x1: float, y0: float, y1: float) -> FloatArray:
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=np.float64)


LINE_W = 0.13


def marking_polygons(scene: Scene) -> list[tuple[FloatArray, str]]:
    """Painted markings as ground polygons in the road frame.

    Returns
    -------
    list of (polygon (k, 2), paint)
        ``paint`` is ``white`` or ``yellow``.
    """
    lw = scene.lane_width
    out: list[tuple[FloatArray, str]] = []
    for key, ang in APPROACH_ANGLES.items():
        ap = scene.approaches[key]
        r = rot2(math.radians(ang))

        def add(poly: FloatArray, paint: str, r: FloatArray = r) -> None:
            out.append((poly @ r.T, paint))

        med = ap.median / 2.0
        ys = ap.y_stop
        yc = ap.cross_half_width
        n_app = ap.n_lanes

        def dashed(
            x: float,
            y_from: float,
            y_to: float,
            solid_from: float,
            add: Callable[[FloatArray, str], None] = add,
        ) -> None:
            y = y_from
            while y < solid_from:
                out_y = min(y + 3.0, solid_from)
                add(_rect(x - LINE_W / 2, x + LINE_W / 2, y, out_y), "white")
                y += 12.0
            if solid_from < y_to:
                add(_rect(x - LINE_W / 2, x + LINE_W / 2, solid_from, y_to), "white")

        for j in range(1, n_app):
            x = med + j * lw
            if j == ap.n_left or j == ap.n_left + ap.n_through:
                dashed(x, -UPSTREAM_M, ys, ys - 45.0)
            else:
                dashed(x, -UPSTREAM_M, ys, ys - 22.0)
        # curb-side edge line (approach side) and the departure side of the arm downstream
        edge = ap.half_width - 0.35
        add(
            _rect(edge - LINE_W / 2, edge + LINE_W / 2, -UPSTREAM_M, -(yc + scene.corner_r + 0.5)),
            "white",
        )
        add(
            _rect(edge - LINE_W / 2, edge + LINE_W / 2, yc + scene.corner_r + 0.5, DOWNSTREAM_M),
            "white",
        )
        for j in range(1, ap.n_through):
            x = med + (ap.n_left + j) * lw
            dashed(x, yc + CROSSWALK_GAP_M + CROSSWALK_W_M + 2.0, DOWNSTREAM_M, DOWNSTREAM_M)
        if ap.n_left:
            x = med + ap.n_left * lw
            add(
                _rect(
                    x - LINE_W / 2,
                    x + LINE_W / 2,
                    yc + CROSSWALK_GAP_M + CROSSWALK_W_M + 1.0,
                    DOWNSTREAM_M,
                ),
                "white",
            )
        # double yellow centre line of the arm upstream of the approach
        if med <= 0.25:
            xs = [(0.05, 0.17), (-0.17, -0.05)]
        else:
            xs = [(med - 0.16, med - 0.04), (-(med - 0.04), -(med - 0.16))]
        for xa, xb in xs:
            add(_rect(xa, xb, -UPSTREAM_M, -(yc + CROSSWALK_GAP_M + CROSSWALK_W_M + 0.6)), "yellow")
        # stop line
        add(_rect(med, med + n_app * lw, ys - 0.5, ys), "white")
        # crosswalk (continental bars parallel to traffic)
        x = -ap.half_width + 0.6
        while x < ap.half_width - 0.9:
            add(
                _rect(x, x + 0.5, -(yc + CROSSWALK_GAP_M + CROSSWALK_W_M), -(yc + CROSSWALK_GAP_M)),
                "white",
            )
            x += 1.15
        # arrows
        movs = ["L"] * ap.n_left + ["T"] * ap.n_through + ["R"] * ap.n_right
        for j, mv in enumerate(movs):
            xc = med + (j + 0.5) * lw
            for ya in (ys - 8.0, ys - 32.0):
                stem = 3.0 if mv == "T" else 2.4
                add(_rect(xc - 0.11, xc + 0.11, ya, ya + stem), "white")
                if mv == "T":
                    add(
                        np.array(
                            [[xc - 0.42, ya + stem], [xc + 0.42, ya + stem], [xc, ya + stem + 1.3]]
                        ),
                        "white",
                    )
                else:
                    sgn = -1.0 if mv == "L" else 1.0
                    x0, x1 = xc, xc + sgn * 0.7
                    add(_rect(min(x0, x1), max(x0, x1), ya + stem - 0.3, ya + stem), "white")
                    add(
                        np.array(
                            [
                                [x1, ya + stem - 0.65],
                                [x1, ya + stem + 0.35],
                                [x1 + sgn * 0.8, ya + stem - 0.15],
                            ]
                        ),
                        "white",
                    )
    return out


def _shade(
    normal: FloatArray, sun: FloatArray, base: FloatArray, ambient: float = 0.5
) -> FloatArray:
    lam = max(0.0, float(normal @ sun))
    sky = 0.12 * max(0.0, float(normal[2]))
    return np.clip(base * (ambient + 0.62 * lam + sky), 0, 255)


def _draw_static_box(
    img: U8Array,
    cam: Camera,
    corners: FloatArray,
    color: FloatArray,
    sun: FloatArray,
    scale: float,
    windows: bool,
    rng: np.random.Generator,
) -> None:
    center = corners.mean(axis=0)
    for name, quad in FACE_QUADS.items():
        q = corners[list(quad)]
        fc = q.mean(axis=0)
        nrm = fc - center
        nrm /= np.linalg.norm(nrm) + 1e-12
        if float(nrm @ (cam.C - fc)) <= 0:
            continue
        poly = _project_poly(cam, q, scale)
        if poly is None:
            continue
        col = _shade(nrm, sun, color)
        cv2.fillConvexPoly(img, poly, col.tolist(), cv2.LINE_AA, SHIFT)
        if windows and name != "top":
            p0, p1, p3 = q[0], q[1], q[3]
            width = float(np.linalg.norm(p1 - p0))
            height = float(np.linalg.norm(p3 - p0))
            nx = int(width // 2.6)
            nz = int((height - 1.0) // 3.2)
            glass = (
                np.array([70.0, 62.0, 55.0]) if rng.random() < 0.5 else np.array([95.0, 80.0, 60.0])
            )
            gcol = _shade(nrm, sun, glass, 0.7)
            for iz in range(nz):
                for ix in range(nx):
                    a0 = (ix * 2.6 + 0.6) / width
                    a1 = (ix * 2.6 + 2.0) / width
                    b0 = (iz * 3.2 + 1.2) / height
                    b1 = (iz * 3.2 + 2.8) / height
                    if a1 > 1 or b1 > 1:
                        continue
                    sub = np.array(
                        [
                            p0 + a * (p1 - p0) + b * (p3 - p0)
                            for a, b in ((a0, b0), (a1, b0), (a1, b1), (a0, b1))
                        ]
                    )
                    ps = _project_poly(cam, sub, scale)
                    if ps is not None:
                        cv2.fillConvexPoly(img, ps, gcol.tolist(), cv2.LINE_AA, SHIFT)


def _shadow_polygon(corners: FloatArray, sun: FloatArray) -> FloatArray:
    """Ground shadow (convex hull) of a set of 3-D points lit from direction ``sun``."""
    pts = corners.reshape(-1, 3)
    g = pts[:, :2] - pts[:, 2:3] / sun[2] * sun[None, :2]
    hull = cv2.convexHull(g.astype(np.float32)).reshape(-1, 2)
    return np.asarray(hull, dtype=np.float64)


def render_background(scene: Scene, supersample: int = 2) -> tuple[U8Array, U8Array]:
    """Render the static background.

    Parameters
    ----------
    scene : Scene
        The scene.
    supersample : int
        Supersampling factor (anti-aliasing of thin markings in the distance).

    Returns
    -------
    bg : ndarray, uint8, shape (H, W, 3)
        Lit background (BGR).
    bg_shadow : ndarray, uint8, shape (H, W, 3)
        The same background in shadow (for vehicle shadows).
    """
    cam = scene.camera
    ss = int(supersample)
    w, h = cam.width * ss, cam.height * ss
    rng = np.random.default_rng(np.random.SeedSequence([scene.seed, 0xB6]))
    fine = _value_noise(rng, 512, 1.0)
    mid = _value_noise(rng, 256, 1.5)
    large = _value_noise(rng, 128, 2.0)
    patch = _value_noise(rng, 128, 3.0)
    pal = {k: np.array(v, dtype=np.float32) for k, v in scene.palette.items()}
    img = np.zeros((h, w, 3), dtype=np.float32)
    dist_all = np.zeros((h, w), dtype=np.float32)
    rb = rot2(scene.bearing)
    hm, hc, cr, sw = scene.main_half, scene.cross_half, scene.corner_r, scene.sidewalk
    chunk = 192
    for r0 in range(0, h, chunk):
        r1 = min(h, r0 + chunk)
        vv, uu = np.mgrid[r0:r1, 0:w].astype(np.float64)
        u = (uu + 0.5) / ss - 0.5
        v = (vv + 0.5) / ss - 0.5
        xy, dist = cam.ground_points(u, v)
        miss = ~np.isfinite(dist) | (dist > 2500.0)
        xy = np.where(miss[..., None], 0.0, xy)
        road = xy @ rb  # local -> road frame
        xr, yr = road[..., 0], road[..., 1]
        ax, ay = np.abs(xr), np.abs(yr)
        qx, qy = ax - hm - cr, ay - hc - cr
        d_block = (
            cr
            - np.hypot(np.minimum(qx, 0), np.minimum(qy, 0))
            + np.minimum(np.maximum(qx, 0), np.maximum(qy, 0))
        )
        lx, ly = xy[..., 0], xy[..., 1]
        n_f = _sample_wrap(fine, lx, ly, 0.035)
        n_m = _sample_wrap(mid, lx, ly, 0.45)
        n_l = _sample_wrap(large, lx, ly, 3.5)
        n_p = _sample_wrap(patch, lx, ly, 6.0)
        asphalt = (
            pal["asphalt"][None, None, :]
            * (1.0 + 0.055 * n_f[..., None] + 0.035 * n_m[..., None] + 0.04 * n_l[..., None])[
                ..., :
            ]
        )
        asphalt = asphalt * np.where(n_p[..., None] > 1.6, 0.86, 1.0)  # repair patches
        side = pal["sidewalk"][None, None, :] * (
            1.0 + 0.04 * n_f[..., None] + 0.05 * n_l[..., None]
        )
        joint = (np.abs(np.mod(xr, 1.6) - 0.8) > 0.77) | (np.abs(np.mod(yr, 1.6) - 0.8) > 0.77)
        side = side * np.where(joint[..., None], 0.82, 1.0)
        grass = pal["grass"][None, None, :] * (
            1.0 + 0.12 * n_f[..., None] + 0.1 * n_m[..., None] + 0.1 * n_l[..., None]
        )
        col = np.where(
            (d_block < 0)[..., None], asphalt, np.where((d_block < sw)[..., None], side, grass)
        )
        curb = (d_block >= 0) & (d_block < 0.2)
        col = np.where(curb[..., None], pal["sidewalk"] * 1.12, col)
        fog = 1.0 - np.exp(-np.where(miss, 0.0, dist) / 700.0)
        col = col * (1 - fog[..., None]) + pal["sky"] * 0.9 * fog[..., None]
        sky_t = np.clip((v / cam.height), 0, 1)[..., None]
        sky = pal["sky"] * (0.93 + 0.1 * sky_t)
        col = np.where(miss[..., None], sky, col)
        img[r0:r1] = col.astype(np.float32)
        dist_all[r0:r1] = np.where(miss, np.inf, dist).astype(np.float32)
    img8 = np.clip(img, 0, 255).astype(np.uint8)
    # markings, painted with a worn alpha
    cover = {"white": np.zeros((h, w), np.uint8), "yellow": np.zeros((h, w), np.uint8)}
    for poly, paint in marking_polygons(scene):
        loc = np.concatenate([poly @ rb.T, np.zeros((len(poly), 1))], axis=1)
        pp = _project_poly(cam, loc, ss)
        if pp is not None:
            cv2.fillPoly(cover[paint], [pp], 255, cv2.LINE_AA, SHIFT)
    # oil drip strips in the lane centres where vehicles wait
    stain = np.zeros((h, w), np.uint8)
    for key, ang in APPROACH_ANGLES.items():
        ap = scene.approaches[key]
        r = rot2(math.radians(ang))
        for j in range(ap.n_lanes):
            xc = ap.median / 2.0 + (j + 0.5) * scene.lane_width
            poly = _rect(xc - 0.45, xc + 0.45, ap.y_stop - 50.0, ap.y_stop - 0.8) @ r.T
            loc = np.concatenate([poly @ rb.T, np.zeros((4, 1))], axis=1)
            pp = _project_poly(cam, loc, ss)
            if pp is not None:
                cv2.fillPoly(stain, [pp], 255, cv2.LINE_AA, SHIFT)
    stain_f = cv2.GaussianBlur(stain, (0, 0), 2.0 * ss).astype(np.float32) / 255.0
    wear = np.clip(
        0.88 + 0.1 * rng.standard_normal((h // 8 + 1, w // 8 + 1)).astype(np.float32), 0.55, 1.0
    )
    wear = cv2.resize(wear, (w, h), interpolation=cv2.INTER_LINEAR)
    imgf = img8.astype(np.float32) * (1.0 - 0.13 * stain_f)[..., None]
    for paint, cov in cover.items():
        a = (cov.astype(np.float32) / 255.0 * wear)[..., None]
        imgf = imgf * (1 - a) + pal[paint] * a
    # static shadows (poles, arms, buildings) on the ground
    smask = np.zeros((h, w), np.uint8)
    for sb in [*scene.statics, *scene.buildings]:
        spoly = _shadow_polygon(sb.corners, scene.sun)
        loc = np.concatenate([spoly, np.zeros((len(spoly), 1))], axis=1)
        pp = _project_poly(cam, loc, ss)
        if pp is not None:
            cv2.fillPoly(smask, [pp], 255, cv2.LINE_AA, SHIFT)
    smask_f = cv2.GaussianBlur(smask, (0, 0), 0.8 * ss).astype(np.float32)[..., None] / 255.0
    shadow_mult = np.array([0.62, 0.57, 0.53], dtype=np.float32)
    imgf = imgf * (1 - smask_f) + imgf * shadow_mult * smask_f
    img8 = np.clip(imgf, 0, 255).astype(np.uint8)
    # buildings (never occlude the roads, see scene._buildings)
    order = sorted(
        scene.buildings, key=lambda b: -float(np.linalg.norm(b.corners.mean(axis=0) - cam.C))
    )
    for b in order:
        _draw_static_box(img8, cam, b.corners, np.array(b.color), scene.sun, ss, True, rng)
    bg = cv2.resize(img8, (cam.width, cam.height), interpolation=cv2.INTER_AREA)
    # vignetting
    yy, xx = np.mgrid[0 : cam.height, 0 : cam.width].astype(np.float32)
    rr = ((xx - cam.width / 2) / (cam.width / 2)) ** 2 + (
        (yy - cam.height / 2) / (cam.height / 2)
    ) ** 2
    vig = (1.0 - 0.12 * rr / 2.0)[..., None]
    bgf = bg.astype(np.float32) * vig
    bg = np.clip(bgf, 0, 255).astype(np.uint8)
    bg_shadow = np.clip(bgf * shadow_mult, 0, 255).astype(np.uint8)
    return bg, bg_shadow


# ----------------------------------------------------------------------------------------------
# per-frame rendering


@dataclass
class _Draw:
    depth: float
    polys: list[tuple[npt.NDArray[np.int32], tuple[float, float, float]]]
    label: int


def _sub(q: FloatArray, a0: float, a1: float, b0: float, b1: float) -> FloatArray:
    p0, p1, p3 = q[0], q[1], q[3]
    return np.array(
        [p0 + a * (p1 - p0) + b * (p3 - p0) for a, b in ((a0, b0), (a1, b0), (a1, b1), (a0, b1))]
    )


BOX_KINDS = ("body", "cabin", "cab", "cargo")
_BIT_BACK = np.array([(i & 1) != 0 for i in range(8)])
_BIT_LEFT = np.array([(i & 2) != 0 for i in range(8)])
_BIT_TOP = np.array([(i & 4) != 0 for i in range(8)])
#: decorations: (box, face, a0, a1, b0, b1, colour or None for tail lights, kinds allowed)
_DETAILS: tuple[
    tuple[int, str, float, float, float, float, tuple[float, float, float] | None, tuple[str, ...]],
    ...,
] = (
    (0, "right", 0.12, 0.25, 0.0, 0.0, (22.0, 22.0, 24.0), ("body",)),
    (0, "right", 0.76, 0.89, 0.0, 0.0, (22.0, 22.0, 24.0), ("body",)),
    (0, "left", 0.12, 0.25, 0.0, 0.0, (22.0, 22.0, 24.0), ("body",)),
    (0, "left", 0.76, 0.89, 0.0, 0.0, (22.0, 22.0, 24.0), ("body",)),
    (0, "right", 0.55, 0.80, 0.0, 0.0, (22.0, 22.0, 24.0), ("cab",)),
    (0, "left", 0.20, 0.45, 0.0, 0.0, (22.0, 22.0, 24.0), ("cab",)),
    (0, "front", 0.05, 0.95, 0.58, 0.92, (60.0, 52.0, 45.0), ("cab",)),
    (0, "right", 0.05, 0.95, 0.58, 0.92, (60.0, 52.0, 45.0), ("cab",)),
    (0, "left", 0.05, 0.95, 0.58, 0.92, (60.0, 52.0, 45.0), ("cab",)),
    (0, "back", 0.04, 0.22, 0.62, 0.86, None, ("body",)),
    (0, "back", 0.78, 0.96, 0.62, 0.86, None, ("body",)),
    (0, "front", 0.06, 0.24, 0.60, 0.80, (215.0, 225.0, 230.0), ("body",)),
    (0, "front", 0.76, 0.94, 0.60, 0.80, (215.0, 225.0, 230.0), ("body",)),
)


def box_parameters(vehicles: list[VehicleSpec]) -> tuple[FloatArray, npt.NDArray[np.int64]]:
    """Box parameters of every vehicle (all vehicle classes have two boxes).

    Returns
    -------
    par : ndarray, shape (n, 2, 8)
        ``back0, back1, width, z0, z1, inset_front, inset_back, inset_side`` per box.
    kind : ndarray of int, shape (n, 2)
        Index into ``BOX_KINDS``.
    """
    par = np.zeros((len(vehicles), 2, 8))
    kind = np.zeros((len(vehicles), 2), dtype=np.int64)
    for i, v in enumerate(vehicles):
        for j, b in enumerate(vehicle_boxes(v)):
            par[i, j] = (*b[:5], *b[6:])
            kind[i, j] = BOX_KINDS.index(b[5])
    return par, kind


def batch_corners(front: FloatArray, heading: FloatArray, par: FloatArray) -> FloatArray:
    """Corners of vehicle boxes, vectorised.

    Parameters
    ----------
    front, heading : ndarray, shape (..., 2)
        Ground front-centre point and unit heading.
    par : ndarray, shape (..., n_boxes, 8)
        Box parameters (see :func:`box_parameters`).

    Returns
    -------
    ndarray, shape (..., n_boxes, 8, 3)
    """
    f = front[..., None, None, :]
    h = heading[..., None, None, :]
    left = np.stack([-heading[..., 1], heading[..., 0]], axis=-1)[..., None, None, :]
    p = par[..., None, :]
    top = _BIT_TOP
    back = np.where(_BIT_BACK, p[..., 1] - top * p[..., 6], p[..., 0] + top * p[..., 5])[..., None]
    side = (np.where(_BIT_LEFT, 0.5, -0.5) * (p[..., 2] - 2.0 * top * p[..., 7]))[..., None]
    z = np.where(_BIT_TOP, p[..., 4], p[..., 3])
    xy = f - h * back + left * side
    return np.concatenate([xy, z[..., None]], axis=-1)


def trajectory_poses(scene: Scene, traffic: Traffic) -> tuple[FloatArray, FloatArray]:
    """Front point and heading of every vehicle in every frame (NaN when absent).

    Returns
    -------
    front, heading : ndarray, shape (n_vehicles, n_frames, 2)
    """
    n, nf = traffic.s.shape
    front = np.full((n, nf, 2), np.nan)
    heading = np.full((n, nf, 2), np.nan)
    for i, spec in enumerate(traffic.vehicles):
        ok = np.isfinite(traffic.s[i])
        if ok.any():
            f, h = vehicle_pose(scene, spec, traffic.s[i, ok])
            front[i, ok] = f
            heading[i, ok] = h
    return front, heading


def _to_fixed(uv: FloatArray) -> npt.NDArray[np.int32]:
    return np.ascontiguousarray(np.round(np.clip(uv, -1e5, 1e5) * SCALE), dtype=np.int32)


class FrameRenderer:
    """Renders frames of a scenario.

    Parameters
    ----------
    scene : Scene
    traffic : Traffic
    noise_sigma : float, optional
        Sensor noise standard deviation (DN); drawn from the seed when omitted.
    supersample : int, optional
        Background supersampling (default 2 up to ~1 Mpx frames, else 1).
    clouds : bool, optional
        Drifting soft cloud shadows (6–12 % darker); drawn from the seed (half of the seeds)
        when omitted.
    """

    def __init__(
        self,
        scene: Scene,
        traffic: Traffic,
        noise_sigma: float | None = None,
        supersample: int | None = None,
        clouds: bool | None = None,
    ) -> None:
        self.scene = scene
        self.traffic = traffic
        self.cam = scene.camera
        rng = np.random.default_rng(np.random.SeedSequence([scene.seed, 0xF4A]))
        if supersample is None:  # 2x up to about 1280x720, beyond that memory matters more
            supersample = 2 if scene.width * scene.height <= 1_000_000 else 1
        self.bg, self.bg_shadow = render_background(scene, supersample)
        self.noise_sigma = (
            float(rng.uniform(1.8, 3.6)) if noise_sigma is None else float(noise_sigma)
        )
        hh, ww = self.cam.height, self.cam.width
        pad = 48
        noise = rng.normal(0.0, self.noise_sigma * 0.7, size=(hh + pad, ww + pad, 3)).astype(
            np.float32
        )
        lum = rng.normal(0.0, self.noise_sigma * 0.7, size=(hh + pad, ww + pad, 1)).astype(
            np.float32
        )
        noise = noise + lum
        self._npos = np.clip(noise, 0, 255).astype(np.uint8)
        self._nneg = np.clip(-noise, 0, 255).astype(np.uint8)
        self._pad = pad
        self._rng = rng
        self.drift = (
            float(rng.uniform(0.03, 0.08)),
            float(rng.uniform(35.0, 90.0)),
            float(rng.uniform(0, 2 * math.pi)),
            float(rng.uniform(0.01, 0.03)),
            float(rng.uniform(8.0, 20.0)),
        )
        self._init_clouds(rng, clouds)
        self.front, self.heading = trajectory_poses(scene, traffic)
        self.box_par, self.box_kind = box_parameters(traffic.vehicles)
        self.colors = np.array([v.color for v in traffic.vehicles]).reshape(-1, 3)
        self.white_body = np.array([v.paint == "white" for v in traffic.vehicles])
        self._static_proj = self._project_statics()
        self.pedestrians = make_pedestrians(scene, traffic.n_frames / traffic.fps)
        self._shadow_polys: list[npt.NDArray[np.int32]] = []

    def _init_clouds(self, rng: np.random.Generator, clouds: bool | None) -> None:
        on = bool(rng.random() < 0.5)
        self.clouds = on if clouds is None else bool(clouds)
        self._cloud_amp = float(rng.uniform(0.06, 0.12))
        ang = float(rng.uniform(0, 2 * math.pi))
        self._wind = float(rng.uniform(2.0, 5.0)) * np.array([math.cos(ang), math.sin(ang)])
        self._cloud_cell = float(rng.uniform(60.0, 150.0)) / 16.0
        self._cloud_tex = _value_noise(rng, 128, 2.5)
        cam = self.cam
        us = np.arange(0, cam.width + 8, 8, dtype=np.float64)
        vs = np.arange(0, cam.height + 8, 8, dtype=np.float64)
        uu, vv = np.meshgrid(us, vs)
        xy, dist = cam.ground_points(uu, vv)
        self._cloud_sky = ~np.isfinite(dist) | (dist > 3000)
        self._cloud_xy = np.where(self._cloud_sky[..., None], 0.0, xy)

    def cloud_field(self, t: float) -> npt.NDArray[np.uint8] | None:
        """Per-pixel light factor (255 = full sun) of the cloud shadows at time ``t``."""
        if not self.clouds:
            return None
        x = self._cloud_xy[..., 0] - self._wind[0] * t
        y = self._cloud_xy[..., 1] - self._wind[1] * t
        n = _sample_wrap(self._cloud_tex, x, y, self._cloud_cell)
        cover = np.clip((n - 0.2) / 0.9, 0.0, 1.0)
        cover = cover * cover * (3 - 2 * cover)
        field = np.where(self._cloud_sky, 1.0, 1.0 - self._cloud_amp * cover)
        small = (field * 255.0).astype(np.float32)
        hs, ws = small.shape
        big = cv2.resize(small, (ws * 8, hs * 8), interpolation=cv2.INTER_LINEAR)
        big = np.ascontiguousarray(big[: self.cam.height, : self.cam.width])
        g8 = np.clip(big, 0, 255).astype(np.uint8)
        return np.asarray(cv2.cvtColor(g8, cv2.COLOR_GRAY2BGR), dtype=np.uint8)

    def gain(self, t: float) -> float:
        """Global illumination gain at time ``t`` (slow drift, e.g. clouds and auto exposure)."""
        a1, p1, ph, a2, p2 = self.drift
        return (
            1.0
            + a1 * math.sin(2 * math.pi * t / p1 + ph)
            + a2 * math.sin(2 * math.pi * t / p2 + 2 * ph)
        )

    def _project_statics(
        self,
    ) -> list[tuple[float, list[tuple[str, npt.NDArray[np.int32], FloatArray]], int]]:
        cam = self.cam
        out: list[tuple[float, list[tuple[str, npt.NDArray[np.int32], FloatArray]], int]] = []
        for i, sb in enumerate(self.scene.statics):
            c = sb.corners
            center = c.mean(axis=0)
            faces: list[tuple[str, npt.NDArray[np.int32], FloatArray]] = []
            for name, quad in FACE_QUADS.items():
                q = c[list(quad)]
                fc = q.mean(axis=0)
                nrm = fc - center
                nrm /= np.linalg.norm(nrm) + 1e-12
                if float(nrm @ (cam.C - fc)) <= 0:
                    continue
                pp = _project_poly(cam, q, 1.0)
                if pp is None:
                    continue
                faces.append((name, pp, _shade(nrm, self.scene.sun, np.array(sb.color))))
                if sb.kind == "head" and name == "back":
                    for k, (b0, b1) in enumerate(((0.70, 0.92), (0.39, 0.61), (0.08, 0.30))):
                        lp = _project_poly(cam, _sub(q, 0.22, 0.78, b0, b1), 1.0)
                        if lp is not None:
                            faces.append((f"lamp{k}", lp, np.zeros(3)))
            if not faces:
                continue
            allp = np.concatenate([f[1] for f in faces]) / SCALE
            if (
                allp[:, 0].max() < 0
                or allp[:, 0].min() > cam.width
                or allp[:, 1].max() < 0
                or allp[:, 1].min() > cam.height
            ):
                continue
            out.append((float(np.linalg.norm(center - cam.C)), faces, i))
        return out

    def render(
        self, frame: int, with_label: bool = False, raw: bool = False
    ) -> tuple[U8Array, npt.NDArray[np.uint16] | None]:
        """Render one frame.

        Parameters
        ----------
        frame : int
            Frame index.
        with_label : bool
            Also return a label image: vehicle id per pixel (0 background, 65535 static objects).
        raw : bool
            Skip blur, illumination drift and noise (for tests).

        Returns
        -------
        img : ndarray, uint8, shape (H, W, 3)
        label : ndarray, uint16, shape (H, W) or None
        """
        scene, cam, tr = self.scene, self.cam, self.traffic
        t = frame / tr.fps
        img = self.bg.copy()
        label = np.zeros((cam.height, cam.width), np.uint16) if with_label else None
        draws: list[
            tuple[float, list[tuple[npt.NDArray[np.int32], tuple[float, float, float]]], int]
        ] = []
        draws += self._vehicle_draws(frame)
        draws += self._pedestrian_draws(t)
        shadow = np.zeros((cam.height, cam.width), np.uint8)
        for poly in self._shadow_polys:
            cv2.fillConvexPoly(shadow, poly, 255, cv2.LINE_8, SHIFT)
        cv2.copyTo(self.bg_shadow, shadow, img)
        for depth, faces, si in self._static_proj:
            sb = scene.statics[si]
            polys: list[tuple[npt.NDArray[np.int32], tuple[float, float, float]]] = []
            lit = -1
            if sb.signal is not None:
                lit = {"R": 0, "Y": 1, "G": 2}[scene.plan.state(sb.signal[0], t)]
            for name, pp, col in faces:
                if name.startswith("lamp"):
                    k = int(name[4])
                    base = ((40, 40, 235), (30, 200, 250), (150, 235, 60))[k]
                    c = base if k == lit else (35, 38, 35)
                    polys.append((pp, (float(c[0]), float(c[1]), float(c[2]))))
                else:
                    polys.append((pp, (float(col[0]), float(col[1]), float(col[2]))))
            draws.append((depth, polys, STATIC_LABEL))
        draws.sort(key=lambda d: -d[0])
        for _, dpolys, lab in draws:
            for pp, dcol in dpolys:
                cv2.fillConvexPoly(img, pp, dcol, cv2.LINE_AA, SHIFT)
                if label is not None:
                    cv2.fillConvexPoly(label, pp, int(lab), cv2.LINE_8, SHIFT)
        if not raw:
            img = np.asarray(cv2.GaussianBlur(img, (3, 3), 0.7), dtype=np.uint8)
            cf = self.cloud_field(t)
            if cf is not None:
                img = np.asarray(cv2.multiply(img, cf, scale=1.0 / 255.0), dtype=np.uint8)
            img = np.asarray(cv2.convertScaleAbs(img, alpha=self.gain(t), beta=0.0), dtype=np.uint8)
            oy, ox = (int(x) for x in self._rng.integers(0, self._pad, size=2))
            hh, ww = cam.height, cam.width
            cv2.add(img, self._npos[oy : oy + hh, ox : ox + ww], dst=img)
            cv2.subtract(img, self._nneg[oy : oy + hh, ox : ox + ww], dst=img)
        return img, label

    def _pedestrian_draws(
        self, t: float
    ) -> list[tuple[float, list[tuple[npt.NDArray[np.int32], tuple[float, float, float]]], int]]:
        cam, sun = self.cam, self.scene.sun
        out: list[
            tuple[float, list[tuple[npt.NDArray[np.int32], tuple[float, float, float]]], int]
        ] = []
        for ped in self.pedestrians:
            st = ped.position(t)
            if st is None:
                continue
            pos, h = st
            uv, depth = cam.project(np.array([pos[0], pos[1], 0.9]))
            if depth < 1.0 or not (-40 < uv[0] < cam.width + 40 and -80 < uv[1] < cam.height + 40):
                continue
            front = pos + h * 0.15
            boxes = [
                (box_corners(front, h, b0, b1, w, z0, z1), col)
                for b0, b1, w, z0, z1, col in person_boxes(ped)
            ]
            allc = np.concatenate([c for c, _ in boxes])
            sp = _shadow_polygon(allc, sun)
            spp = _project_poly(cam, np.concatenate([sp, np.zeros((len(sp), 1))], axis=1), 1.0)
            if spp is not None:
                self._shadow_polys.append(spp)
            polys: list[tuple[npt.NDArray[np.int32], tuple[float, float, float]]] = []
            for c, col in boxes:
                center = c.mean(axis=0)
                for quad in FACE_QUADS.values():
                    q = c[list(quad)]
                    fc = q.mean(axis=0)
                    nrm = fc - center
                    nrm /= np.linalg.norm(nrm) + 1e-12
                    if float(nrm @ (cam.C - fc)) <= 0:
                        continue
                    pp = _project_poly(cam, q, 1.0)
                    if pp is not None:
                        cc = _shade(nrm, sun, np.array(col))
                        polys.append((pp, (float(cc[0]), float(cc[1]), float(cc[2]))))
            out.append(
                (
                    float(np.linalg.norm(np.array([pos[0], pos[1], 0.9]) - cam.C)),
                    polys,
                    PEDESTRIAN_LABEL,
                )
            )
        return out

    def _vehicle_draws(
        self, frame: int
    ) -> list[tuple[float, list[tuple[npt.NDArray[np.int32], tuple[float, float, float]]], int]]:
        cam, sun, tr = self.cam, self.scene.sun, self.traffic
        self._shadow_polys = []
        idx = tr.present(frame)
        if idx.size == 0:
            return []
        corners = batch_corners(
            self.front[idx, frame], self.heading[idx, frame], self.box_par[idx]
        )  # (n,2,8,3)
        n = idx.size
        flat = corners.reshape(n, 16, 3)
        pc = (flat - cam.C) @ cam.R.T
        ok = np.all(pc[..., 2] > 0.5, axis=1)
        # partly behind the camera plane (right under the camera): drawn with clipped faces
        near = ~ok & np.any(pc[..., 2] > 0.5, axis=1)
        k = cam.K
        zs = np.where(pc[..., 2] > 0.05, pc[..., 2], 0.05)
        uv = np.stack(
            [
                k[0, 0] * pc[..., 0] / zs + k[0, 1] * pc[..., 1] / zs + k[0, 2],
                k[1, 1] * pc[..., 1] / zs + k[1, 2],
            ],
            axis=-1,
        )
        ok &= (uv[..., 0].max(axis=1) > -5) & (uv[..., 0].min(axis=1) < cam.width + 5)
        ok &= (uv[..., 1].max(axis=1) > -5) & (uv[..., 1].min(axis=1) < cam.height + 5)
        visible_near = near.copy()
        ok |= near
        # shadows: corners pushed along the sun onto the ground
        g = flat[..., :2] - flat[..., 2:3] / sun[2] * sun[:2]
        gp = np.concatenate([g, np.zeros((n, 16, 1))], axis=-1)
        gpc = (gp - cam.C) @ cam.R.T
        gz = np.where(gpc[..., 2] > 0.05, gpc[..., 2], 0.05)
        guv = np.stack(
            [
                k[0, 0] * gpc[..., 0] / gz + k[0, 1] * gpc[..., 1] / gz + k[0, 2],
                k[1, 1] * gpc[..., 1] / gz + k[1, 2],
            ],
            axis=-1,
        )
        gok = np.all(gpc[..., 2] > 0.3, axis=1)
        uv = uv.reshape(n, 2, 8, 2)
        quads = corners[:, :, FACE_IDX]  # (n,2,5,4,3)
        fc = quads.mean(axis=3)
        bc = corners.mean(axis=2)[:, :, None, :]
        nrm = fc - bc
        nrm /= np.linalg.norm(nrm, axis=-1, keepdims=True) + 1e-12
        vis = np.einsum("abfk,abfk->abf", nrm, cam.C - fc) > 0
        lam = np.clip(nrm @ sun, 0, None)
        sky = 0.12 * np.clip(nrm[..., 2], 0, None)
        base = np.broadcast_to(self.colors[idx][:, None, None, :], (n, 2, 5, 3)).copy()
        kind = self.box_kind[idx]
        glass = np.array([52.0, 46.0, 40.0])
        is_cabin = (kind == 1)[:, :, None] & (np.arange(5) != 4)[None, None, :]
        base = np.where(is_cabin[..., None], 0.25 * base + 0.75 * glass, base)
        cargo = (kind == 3)[:, :, None] & ~self.white_body[idx][:, None, None]
        base = np.where(cargo[..., None], np.array([225.0, 226.0, 224.0]), base)
        amb = np.where(is_cabin, 0.75, 0.5)
        col = np.clip(base * (amb + 0.62 * lam + sky)[..., None], 0, 255)
        quv = uv[:, :, FACE_IDX]  # (n,2,5,4,2)
        qfix = _to_fixed(quv)
        # decorations
        det_polys: list[
            tuple[int, int, int, npt.NDArray[np.int32], tuple[float, float, float]]
        ] = []
        braking = tr.a[idx, frame] < -0.6
        for bi, fname, a0, a1, b0, b1, dcol, kinds in _DETAILS:
            fi = FACE_NAMES.index(fname)
            sel = np.isin(kind[:, bi], [BOX_KINDS.index(kk) for kk in kinds]) & vis[:, bi, fi] & ok
            if not sel.any():
                continue
            q = quads[sel, bi, fi]  # (m,4,3)
            if b1 == 0.0:
                hgt = q[:, 3, 2] - q[:, 0, 2]
                bb1 = np.minimum(0.68, 0.8 * hgt) / np.maximum(hgt, 1e-6)
            else:
                bb1 = np.full(q.shape[0], b1)
            p0, p1, p3 = q[:, 0], q[:, 1], q[:, 3]
            pts = np.stack(
                [
                    p0 + a * (p1 - p0) + b[:, None] * (p3 - p0)
                    for a, b in (
                        (a0, np.full_like(bb1, b0)),
                        (a1, np.full_like(bb1, b0)),
                        (a1, bb1),
                        (a0, bb1),
                    )
                ],
                axis=1,
            )
            dpc = (pts - cam.C) @ cam.R.T
            duv = np.stack(
                [
                    k[0, 0] * dpc[..., 0] / dpc[..., 2]
                    + k[0, 1] * dpc[..., 1] / dpc[..., 2]
                    + k[0, 2],
                    k[1, 1] * dpc[..., 1] / dpc[..., 2] + k[1, 2],
                ],
                axis=-1,
            )
            dfix = _to_fixed(duv)
            for m, svi in enumerate(np.flatnonzero(sel)):
                if dcol is None:
                    c = (45.0, 45.0, 250.0) if braking[svi] else (40.0, 40.0, 150.0)
                else:
                    c = dcol
                det_polys.append((int(svi), bi, fi, dfix[m], c))
        det_by: dict[
            tuple[int, int], list[tuple[int, npt.NDArray[np.int32], tuple[float, float, float]]]
        ] = {}
        for dvi, dbi, dfi_, dpp, dc in det_polys:
            det_by.setdefault((dvi, dbi), []).append((dfi_, dpp, dc))
        out: list[
            tuple[float, list[tuple[npt.NDArray[np.int32], tuple[float, float, float]]], int]
        ] = []
        dist_box = np.linalg.norm(bc[:, :, 0, :] - cam.C, axis=-1)  # (n,2)
        for vi in range(n):
            if not ok[vi]:
                continue
            if gok[vi]:
                hull = cv2.convexHull(guv[vi].astype(np.float32)).reshape(-1, 2)
                self._shadow_polys.append(_to_fixed(hull.astype(np.float64)))
            else:
                ghull = cv2.convexHull(g[vi].astype(np.float32)).reshape(-1, 2).astype(np.float64)
                gpp = _project_poly(
                    cam, np.concatenate([ghull, np.zeros((len(ghull), 1))], axis=1), 1.0
                )
                if gpp is not None:
                    self._shadow_polys.append(gpp)
            order = [0, 1] if kind[vi, 1] == 1 or dist_box[vi, 0] >= dist_box[vi, 1] else [1, 0]
            polys: list[tuple[npt.NDArray[np.int32], tuple[float, float, float]]] = []
            if visible_near[vi]:
                for bi in order:
                    for fi in range(5):
                        if vis[vi, bi, fi]:
                            cpp = _project_poly(cam, quads[vi, bi, fi], 1.0)
                            if cpp is not None:
                                cc = col[vi, bi, fi]
                                polys.append((cpp, (float(cc[0]), float(cc[1]), float(cc[2]))))
                out.append(
                    (
                        float(np.linalg.norm(corners[vi].reshape(-1, 3).mean(axis=0) - cam.C)),
                        polys,
                        int(tr.vehicles[int(idx[vi])].id),
                    )
                )
                continue
            for bi in order:
                dets = det_by.get((vi, bi), [])
                for fi in range(5):
                    if not vis[vi, bi, fi]:
                        continue
                    cc = col[vi, bi, fi]
                    polys.append((qfix[vi, bi, fi], (float(cc[0]), float(cc[1]), float(cc[2]))))
                    for dfi, pp, c in dets:
                        if dfi == fi:
                            polys.append((pp, c))
            out.append(
                (
                    float(np.linalg.norm(corners[vi].reshape(-1, 3).mean(axis=0) - cam.C)),
                    polys,
                    int(tr.vehicles[int(idx[vi])].id),
                )
            )
        return out

    def frames(self, with_label: bool = False) -> Iterator[U8Array]:
        """Iterate over all frames (BGR uint8)."""
        for f in range(self.traffic.n_frames):
            yield self.render(f, with_label)[0]
