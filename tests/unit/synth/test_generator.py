"""The scenario generator: determinism, geometry, truth consistent with the rendering."""

from __future__ import annotations

import itertools

import cv2
import numpy as np
import pytest

from pipeline.scanline import parse_scanlines
from pipeline.synth import Scenario, build_scenario
from pipeline.synth.render import STATIC_LABEL
from pipeline.synth.traffic import VEHICLE_TYPES

TINY_SIZE = (384, 216)  # as in conftest.py
TINY_SECONDS = 5.0


def test_same_seed_same_scenario(tiny: Scenario) -> None:
    again = build_scenario(seed=3, seconds=TINY_SECONDS, size=TINY_SIZE, fps=15.0)
    assert again.scanlines_json() == tiny.scanlines_json()
    assert again.camera_json() == tiny.camera_json()
    for key, col in tiny.truth.rows.items():
        assert np.array_equal(col, again.truth.rows[key]), key
    r1, r2 = tiny.renderer(), again.renderer()
    for f in (0, tiny.n_frames - 1):
        assert np.array_equal(r1.render(f)[0], r2.render(f)[0])


def test_other_seed_other_scene(tiny: Scenario) -> None:
    other = build_scenario(seed=4, seconds=2.0, size=TINY_SIZE, fps=15.0)
    assert other.camera_json()["rvec"] != tiny.camera_json()["rvec"]


@pytest.mark.parametrize("seed", [0, 7, 11, 19, 23])
def test_every_seed_gives_a_usable_scene(seed: int) -> None:
    sc = build_scenario(seed=seed, seconds=1.0, size=(640, 360), fps=10.0)
    assert len(sc.scanlines) >= 4
    params = sc.scene.camera_params
    assert 8.0 <= params["height_m"] <= 15.0
    assert 20.0 <= params["tilt_deg"] <= 40.0
    parsed = parse_scanlines(sc.scanlines_json(), frame_size=(640, 360))
    assert [s.id for s in parsed] == [s.scanline.id for s in sc.scanlines]
    assert {p.movement for p in sc.scene.paths} >= {"L", "T"}


def test_scanlines_follow_the_lane(tiny: Scenario) -> None:
    cam = tiny.scene.camera
    for ssl in tiny.scanlines:
        path = tiny.scene.paths[ssl.path]
        s = np.linspace(*ssl.s_range, 50)
        uv, depth = cam.project(np.concatenate([path.at(s), np.zeros((50, 1))], axis=1))
        assert np.all(depth > 0)
        pts = ssl.scanline.pixels().astype(float)
        d = np.min(np.hypot(*(uv[:, None, :] - pts[None, :, :]).transpose(2, 0, 1)), axis=1)
        assert d.max() < 1.5, ssl.scanline.id


def test_camera_json_projects_truth(tiny: Scenario) -> None:
    cal = tiny.camera_json()
    assert cal["crs"] == "EPSG:32618"
    assert cal["image_size"] == list(TINY_SIZE)
    assert cal["ground"] == {"type": "plane", "z": cal["origin"][2]}
    assert cal["reprojection"]["rms_px"] == 0.0
    rows = tiny.truth.rows
    origin = np.array(cal["origin"])
    # truth x, y are local metres here; the CSV adds the origin (CRS coordinates)
    world = np.stack(
        [rows["x"] + origin[0], rows["y"] + origin[1], np.full(rows["x"].size, origin[2])], axis=1
    )
    uv, _ = cv2.projectPoints(
        world - origin,
        np.array(cal["rvec"]),
        np.array(cal["tvec"]),
        np.array(cal["K"]),
        np.array(cal["dist"]),
    )
    err = np.hypot(*(uv.reshape(-1, 2) - np.stack([rows["u"], rows["v"]], axis=1)).T)
    assert err.max() < 1e-6
    p = np.array(cal["P"])
    h = (p @ np.concatenate([world - origin, np.ones((world.shape[0], 1))], axis=1).T).T
    assert np.allclose(h[:, :2] / h[:, 2:], uv.reshape(-1, 2), atol=1e-6)
    lat0, lon0 = 40.496326, -74.446131
    from pyproj import Transformer

    lon, lat = Transformer.from_crs("EPSG:32618", "EPSG:4326", always_xy=True).transform(
        origin[0], origin[1]
    )
    assert abs(lat - lat0) < 1e-4 and abs(lon - lon0) < 1e-4


def test_truth_front_is_on_the_rendered_vehicle(tiny: Scenario) -> None:
    rend = tiny.renderer()
    rows = tiny.truth.rows
    assert rows["frame"].size > 50
    pix = {s.scanline.id: (s.scanline.pixels(), s.scanline.arclength()) for s in tiny.scanlines}
    checked = own = 0
    for f in np.unique(rows["frame"])[:: max(1, len(np.unique(rows["frame"])) // 12)]:
        _, label = rend.render(int(f), with_label=True, raw=True)
        assert label is not None
        sel = np.flatnonzero(rows["frame"] == f)
        for i in sel:
            vid = int(rows["vehicle_id"][i])
            px, arc = pix[str(rows["scanline_id"][i])]
            # the scanline pixel at s_px is covered by this vehicle, or by one in front of it
            k = int(np.argmin(np.abs(arc - rows["s_px"][i])))
            u, v = px[k]
            win = label[max(0, v - 1) : v + 2, max(0, u - 1) : u + 2]
            assert np.any((win != 0) & (win != STATIC_LABEL)) or np.any(win == STATIC_LABEL)
            own += int(np.any(win == vid))
            # the ground front point is on the vehicle's rendered body (or an occluder)
            gu, gv = round(rows["u"][i]), round(rows["v"][i])
            if 0 <= gu < TINY_SIZE[0] and 0 <= gv < TINY_SIZE[1]:
                g = label[max(0, gv - 1) : gv + 2, max(0, gu - 1) : gu + 2]
                assert np.any(g != 0)
            checked += 1
    assert checked > 20
    assert own >= 0.7 * checked  # the rest are hidden by a vehicle in front


def test_truth_leading_edge_and_events(tiny: Scenario) -> None:
    rows = tiny.truth.rows
    lengths = {s.scanline.id: s.length_px for s in tiny.scanlines}
    for sid, length in lengths.items():
        sel = rows["scanline_id"] == sid
        assert np.all(rows["s_px"][sel] >= 0) and np.all(rows["s_px"][sel] <= length + 1e-6)
    # the rendered leading edge is never behind the ground front point by more than a pixel or two
    assert np.percentile(rows["s_px"] - rows["s_px_ground"], 2) > -3.0
    for e in tiny.truth.events:
        for key in ("entry_time_s", "exit_time_s"):
            t = e[key]
            assert t is None or 0.0 < float(t) <= TINY_SECONDS  # type: ignore[arg-type]
        if e["entry_time_s"] is not None and e["exit_time_s"] is not None:
            assert float(e["exit_time_s"]) > float(e["entry_time_s"])  # type: ignore[arg-type]


def test_traffic_is_physical(tiny: Scenario) -> None:
    tr = tiny.traffic
    assert np.nanmin(tr.v) >= 0.0
    assert np.nanmax(tr.v) < 17.0
    assert np.nanmax(tr.a) < 2.6 and np.nanmin(tr.a) > -9.0
    ds = np.diff(tr.s, axis=1)
    assert np.all(ds[np.isfinite(ds)] >= -1e-9)  # monotone along the path
    paths = tiny.scene.paths
    for pi in range(len(paths)):
        ids = [i for i, v in enumerate(tr.vehicles) if v.path == pi]
        for a, b in itertools.pairwise(ids):
            gap = tr.s[a] - tr.vehicles[a].length - tr.s[b]
            assert np.nanmin(gap, initial=np.inf) > 0.3
    kinds = {v.kind for v in tr.vehicles}
    assert kinds <= {t[0] for t in VEHICLE_TYPES}


def test_red_light_queue_and_restart() -> None:
    sc = build_scenario(seed=5, seconds=60.0, size=(320, 180), fps=10.0)
    tr = sc.traffic
    stopped = np.nansum(tr.v < 0.1, axis=1)
    assert (stopped > 20).sum() >= 5  # several vehicles wait at a red light
    restarted = [
        i
        for i in range(len(tr.vehicles))
        if stopped[i] > 20 and np.nanmax(tr.v[i, np.nanargmin(tr.v[i]) :]) > 4
    ]
    assert restarted


def test_frame_statistics(tiny: Scenario) -> None:
    rend = tiny.renderer()
    img, _ = rend.render(0)
    assert img.shape == (TINY_SIZE[1], TINY_SIZE[0], 3) and img.dtype == np.uint8
    raw, _ = rend.render(0, raw=True)
    noise = img.astype(float) - raw.astype(float)
    assert 0.5 < noise.std() < 25
    assert 40 < img.mean() < 220


def test_clouds_and_pedestrians(tiny: Scenario) -> None:
    from pipeline.synth.render import FrameRenderer

    on = FrameRenderer(tiny.scene, tiny.traffic, clouds=True)
    off = FrameRenderer(tiny.scene, tiny.traffic, clouds=False)
    assert off.cloud_field(1.0) is None
    field = on.cloud_field(1.0)
    assert field is not None and field.shape == (TINY_SIZE[1], TINY_SIZE[0], 3)
    assert field.min() >= 255 * 0.87
    assert on.pedestrians  # people on crosswalks and sidewalks
    ped = on.pedestrians[0]
    assert ped.position(ped.t0 - 1.0) is None
    pos = ped.position(ped.t0 + 0.5 * ped.duration)
    assert pos is not None and np.isfinite(pos[0]).all()
