"""Pedestrians: people on the crosswalks (during their walk phase) and along the sidewalks.

They are not part of the vehicle truth; on the STmaps they are small crossing objects, like
the cross-street vehicles, and they occlude and cast shadows like everything else.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from pipeline.synth.scene import (
    APPROACH_ANGLES,
    CROSSWALK_GAP_M,
    CROSSWALK_W_M,
    Scene,
    rot2,
)

FloatArray = npt.NDArray[np.float64]

SHIRTS = (
    (40, 40, 40),
    (200, 200, 200),
    (150, 60, 30),
    (40, 40, 160),
    (60, 120, 60),
    (30, 150, 200),
    (120, 90, 150),
)
TROUSERS = ((35, 35, 40), (90, 60, 40), (60, 60, 60), (120, 130, 140), (150, 150, 150))
SKIN = ((140, 170, 210), (90, 120, 160), (60, 80, 110))


@dataclass(frozen=True)
class Pedestrian:
    """A person walking a straight line at constant speed.

    Attributes
    ----------
    start, end : ndarray, shape (2,)
        Local ground coordinates.
    t0 : float
        Time at ``start`` (seconds from the clip start).
    speed : float
        Walking speed, m/s.
    height : float
        Body height, m.
    shirt, trousers, skin : tuple of float
        BGR colours.
    """

    start: FloatArray
    end: FloatArray
    t0: float
    speed: float
    height: float
    shirt: tuple[float, float, float]
    trousers: tuple[float, float, float]
    skin: tuple[float, float, float]

    @property
    def duration(self) -> float:
        """Walking time from start to end."""
        return float(np.hypot(*(self.end - self.start))) / self.speed

    def position(self, t: float) -> tuple[FloatArray, FloatArray] | None:
        """Ground position and unit heading at time ``t`` (None when not walking)."""
        dt = t - self.t0
        if dt < 0 or dt > self.duration:
            return None
        d = self.end - self.start
        h = d / np.hypot(*d)
        sway = 0.04 * math.sin(2 * math.pi * dt * self.speed / 1.4)
        left = np.array([-h[1], h[0]])
        return self.start + h * self.speed * dt + left * sway, h


def _person(rng: np.random.Generator, start: FloatArray, end: FloatArray, t0: float) -> Pedestrian:
    def col(options: tuple[tuple[int, int, int], ...]) -> tuple[float, float, float]:
        c = np.array(options[int(rng.integers(len(options)))], dtype=np.float64) * rng.uniform(
            0.85, 1.1
        )
        return (float(c[0]), float(c[1]), float(c[2]))

    return Pedestrian(
        start=start,
        end=end,
        t0=t0,
        speed=float(rng.uniform(1.05, 1.6)),
        height=float(rng.uniform(1.55, 1.9)),
        shirt=col(SHIRTS),
        trousers=col(TROUSERS),
        skin=col(SKIN),
    )


def make_pedestrians(scene: Scene, seconds: float) -> list[Pedestrian]:
    """Draw the pedestrians of a scenario (deterministic per scene seed)."""
    rng = np.random.default_rng(np.random.SeedSequence([scene.seed, 0x9ED]))
    rb = rot2(scene.bearing)
    out: list[Pedestrian] = []
    for key, ang in APPROACH_ANGLES.items():
        ap = scene.approaches[key]
        r = rot2(math.radians(ang))

        def local(p: FloatArray, r: FloatArray = r) -> FloatArray:
            return np.asarray(rb @ (r @ p))

        group = "cross-through" if ap.main else "main-through"
        rate = float(rng.uniform(0.04, 0.14))
        y_a = -(ap.cross_half_width + CROSSWALK_GAP_M + CROSSWALK_W_M)
        y_b = -(ap.cross_half_width + CROSSWALK_GAP_M)
        xe = ap.half_width + 0.5 * scene.sidewalk
        t = -25.0
        while t < seconds:
            if scene.plan.state(group, t) == "G" and rng.random() < rate * 0.5:
                y = float(rng.uniform(y_a + 0.4, y_b - 0.4))
                sgn = 1.0 if rng.random() < 0.5 else -1.0
                a = np.array([-sgn * xe, y])
                b = np.array([sgn * xe, y + float(rng.normal(0, 0.3))])
                out.append(_person(rng, local(a), local(b), t))
            t += 0.5
        # people along the right-hand sidewalk of this arm
        xs = ap.half_width + float(rng.uniform(0.6, 0.9)) * scene.sidewalk
        t = -60.0
        while t < seconds:
            t += float(rng.exponential(1.0 / 0.03))
            y_far = -float(rng.uniform(60.0, 110.0))
            y_near = -(ap.cross_half_width + scene.sidewalk + 1.0)
            a, b = np.array([xs, y_far]), np.array([xs, y_near])
            if rng.random() < 0.5:
                a, b = b, a
            out.append(_person(rng, local(a), local(b), t))
    return out


def person_boxes(
    p: Pedestrian,
) -> list[tuple[float, float, float, float, float, tuple[float, float, float]]]:
    """Boxes of a person: legs, torso, head.

    Returns
    -------
    list of (back0, back1, width, z0, z1, colour)
        Relative to a front point 0.15 m ahead of the body centre.
    """
    h = p.height
    return [
        (0.05, 0.25, 0.36, 0.0, 0.47 * h, p.trousers),
        (0.02, 0.28, 0.44, 0.47 * h, 0.82 * h, p.shirt),
        (0.06, 0.24, 0.2, 0.84 * h, h, p.skin),
    ]
