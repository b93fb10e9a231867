"""Ground-truth scenario generator: a signalised intersection seen by a high pole camera.

``build_scenario(seed, seconds, (w, h), fps)`` returns the scene, the simulated traffic, the
scanlines and the truth; ``FrameRenderer`` renders the frames. File writing (video, JSON, CSV)
is done by ``simt synth`` (``simt.commands.synth``), which keeps this package pure.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from pyproj import Transformer

from pipeline.synth.camera import Camera, calibration_dict
from pipeline.synth.render import FrameRenderer
from pipeline.synth.scene import Scene, build_scene
from pipeline.synth.traffic import Traffic, simulate
from pipeline.synth.truth import SynthScanline, TruthTable, compute_truth, make_scanlines

__all__ = [
    "CRS",
    "ORIGIN_LATLON",
    "Camera",
    "FrameRenderer",
    "Scenario",
    "SynthScanline",
    "TruthTable",
    "build_scenario",
    "site_origin",
]

CRS = "EPSG:32618"
#: the seed report's site (New Brunswick train station intersection)
ORIGIN_LATLON = (40.496326, -74.446131)
GROUND_Z = 22.0


def site_origin() -> npt.NDArray[np.float64]:
    """Local origin ``[x0, y0, z0]`` in EPSG:32618 (UTM 18N), rounded to the centimetre."""
    tr = Transformer.from_crs("EPSG:4326", CRS, always_xy=True)
    x, y = tr.transform(ORIGIN_LATLON[1], ORIGIN_LATLON[0])
    return np.array([round(float(x), 2), round(float(y), 2), GROUND_Z])


@dataclass
class Scenario:
    """Everything about one generated scenario except the pixels."""

    seed: int
    seconds: float
    fps: float
    scene: Scene
    traffic: Traffic
    scanlines: list[SynthScanline]
    truth: TruthTable
    origin: npt.NDArray[np.float64]

    @property
    def n_frames(self) -> int:
        """Number of frames."""
        return self.traffic.n_frames

    def renderer(
        self, noise_sigma: float | None = None, clouds: bool | None = None
    ) -> FrameRenderer:
        """A frame renderer for this scenario (precomputes the background).

        Parameters
        ----------
        noise_sigma : float, optional
            Sensor noise sigma (DN); drawn from the seed when omitted.
        clouds : bool, optional
            Drifting cloud shadows; drawn from the seed when omitted.
        """
        return FrameRenderer(self.scene, self.traffic, noise_sigma=noise_sigma, clouds=clouds)

    def camera_json(self) -> dict[str, Any]:
        """The true camera, CALIB.json format."""
        return calibration_dict(self.scene.camera, self.origin, CRS)

    def scanlines_json(self) -> dict[str, Any]:
        """SCANLINES.json content."""
        return {
            "scanlines": [
                {
                    "id": s.scanline.id,
                    "points": np.asarray(s.scanline.points).astype(int).tolist(),
                    "movement": s.scanline.movement,
                }
                for s in self.scanlines
            ]
        }

    def scene_json(self) -> dict[str, Any]:
        """scene.json content: seed, sizes, lanes, signal plan, vehicles, camera, sun."""
        sc = self.scene
        org = self.origin
        sl_by_path = {s.path: s.scanline.id for s in self.scanlines}
        lanes = []
        for i, p in enumerate(sc.paths):
            ap = sc.approaches[p.approach]
            step = max(1, round(2.0 / 0.25))
            lanes.append(
                {
                    "id": p.id,
                    "approach": ap.compass,
                    "movement": {"L": "left", "T": "through", "R": "right"}[p.movement],
                    "lane": p.lane,
                    "road": "main" if ap.main else "cross",
                    "width_m": round(p.lane_width, 3),
                    "signal_group": p.group,
                    "scanline_id": sl_by_path.get(i),
                    "length_m": round(p.length, 2),
                    "stop_line_m": round(p.stop_s, 2),
                    "turn_m": [round(p.turn_s[0], 2), round(p.turn_s[1], 2)]
                    if p.movement != "T"
                    else None,
                    "turn_radius_m": None if not math.isfinite(p.radius) else round(p.radius, 2),
                    "scanline_path_range_m": None
                    if i not in sl_by_path
                    else [
                        round(v, 2) for v in next(s.s_range for s in self.scanlines if s.path == i)
                    ],
                    "centerline_crs": (p.xy[::step] + org[:2]).round(3).tolist(),
                }
            )
        plan = sc.plan
        tr = self.traffic
        vehicles = []
        for i, v in enumerate(tr.vehicles):
            ok = np.isfinite(tr.s[i])
            fr = np.flatnonzero(ok)
            vehicles.append(
                {
                    "id": v.id,
                    "lane": sc.paths[v.path].id,
                    "type": v.kind,
                    "length": round(v.length, 3),
                    "width": round(v.width, 3),
                    "height": round(v.height, 3),
                    "color_bgr": [round(c, 1) for c in v.color],
                    "paint": v.paint,
                    "desired_speed_mps": round(v.v0, 3),
                    "first_frame": int(fr[0]),
                    "last_frame": int(fr[-1]),
                    "max_speed_mps": round(float(np.nanmax(tr.v[i])), 3),
                    "mean_speed_mps": round(float(np.nanmean(tr.v[i])), 3),
                    "min_speed_mps": round(float(np.nanmin(tr.v[i])), 3),
                }
            )
        return {
            "generator": "simt synth",
            "seed": self.seed,
            "fps": self.fps,
            "size": [sc.width, sc.height],
            "seconds": self.seconds,
            "frames": self.n_frames,
            "crs": CRS,
            "origin": org.tolist(),
            "origin_latlon": list(ORIGIN_LATLON),
            "road": {
                "bearing_deg": round(math.degrees(sc.bearing), 3),
                "lane_width_m": round(sc.lane_width, 3),
                "main_half_width_m": round(sc.main_half, 3),
                "cross_half_width_m": round(sc.cross_half, 3),
                "sidewalk_m": round(sc.sidewalk, 3),
                "corner_radius_m": round(sc.corner_r, 3),
            },
            "camera": {k: round(v, 4) for k, v in sc.camera_params.items()},
            "sun": {k: round(v, 3) for k, v in sc.sun_params.items()},
            "lanes": lanes,
            "signal_plan": {
                "cycle_s": round(plan.cycle, 3),
                "offset_s": round(plan.offset, 3),
                "note": "state(group, t): phase clock = (t + offset) mod cycle",
                "phases": [
                    {
                        "name": p.name,
                        "groups": list(p.groups),
                        "green_s": round(p.green, 3),
                        "yellow_s": p.yellow,
                        "all_red_s": p.all_red,
                    }
                    for p in plan.phases
                ],
            },
            "vehicles": vehicles,
        }


def build_scenario(
    seed: int = 0, seconds: float = 90.0, size: tuple[int, int] = (1280, 720), fps: float = 30.0
) -> Scenario:
    """Build a scenario: scene, traffic, scanlines and truth (no pixels yet).

    Parameters
    ----------
    seed : int
        Random seed; everything (geometry, camera, traffic, noise) follows from it.
    seconds : float
        Clip length.
    size : (w, h)
        Image size (even numbers).
    fps : float
        Frame rate.

    Returns
    -------
    Scenario
    """
    w, h = size
    if w < 64 or h < 64 or w % 2 or h % 2:
        raise ValueError(f"size must be even and at least 64x64, got {w}x{h}")
    if not (0 < seconds <= 3600):
        raise ValueError(f"seconds must be in (0, 3600], got {seconds}")
    if not (1 <= fps <= 120):
        raise ValueError(f"fps must be in [1, 120], got {fps}")
    scene = build_scene(seed, w, h, fps)
    traffic = simulate(scene, seconds)
    scanlines = make_scanlines(scene)
    truth = compute_truth(scene, traffic, scanlines)
    return Scenario(
        seed=int(seed),
        seconds=float(seconds),
        fps=float(fps),
        scene=scene,
        traffic=traffic,
        scanlines=scanlines,
        truth=truth,
        origin=site_origin(),
    )
