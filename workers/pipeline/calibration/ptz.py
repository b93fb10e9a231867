"""PTZ recalibration against a bank of calibrated reference views.

For a new frame: SIFT features, Lowe's ratio test, RANSAC homography to every reference
view; the reference with the most inliers wins (refused below ``min_inliers``). A PTZ
camera rotates about (nearly) its optical centre and zooms, so the homography is
``H = K_ref · R_rel · K_new⁻¹``; we solve for the new focal length and the relative
rotation (closed form, then least squares on the inliers) and compose the new
calibration ``R_new = R_relᵀ · R_ref`` with the reference's camera centre.

:class:`MotionDetector` tells when the camera moved during a video (sparse optical flow
+ a robust homography, corner displacement above a threshold).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import least_squares

from pipeline.calibration.errors import CalibrationError, PTZMatchError
from pipeline.calibration.intrinsics import undistort_pixels
from pipeline.calibration.model import Calibration, rotation_from_rvec, rvec_from_rotation

FloatArray = NDArray[np.float64]


def _gray(img: NDArray[Any]) -> NDArray[np.uint8]:
    if img.ndim == 3:
        img = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
    if img.dtype != np.uint8:
        img = np.clip(img, 0, 255).astype(np.uint8)
    return np.ascontiguousarray(img)


@dataclass
class Features:
    """SIFT keypoint coordinates (pixels) and descriptors of one image."""

    points: FloatArray
    descriptors: NDArray[np.float32]


def sift_features(image: NDArray[Any], max_features: int = 4000) -> Features:
    """Detect SIFT features.

    Parameters
    ----------
    image : ndarray
        Grey or BGR image.
    max_features : int
        Keep the strongest ``max_features``.

    Returns
    -------
    Features
    """
    sift = cv2.SIFT_create(nfeatures=max_features)  # type: ignore[attr-defined]
    kps, desc = sift.detectAndCompute(_gray(image), None)
    if desc is None or not kps:
        return Features(np.zeros((0, 2)), np.zeros((0, 128), np.float32))
    pts = np.array([k.pt for k in kps], dtype=float)
    return Features(pts, np.asarray(desc, dtype=np.float32))


def match_features(a: Features, b: Features, ratio: float = 0.75) -> tuple[FloatArray, FloatArray]:
    """Lowe ratio-test matches from ``a`` to ``b`` (mutual uniqueness on ``b``).

    Returns
    -------
    pa, pb : ndarray, shape (M, 2)
        Matched pixel coordinates.
    """
    if len(a.points) < 2 or len(b.points) < 2:
        return np.zeros((0, 2)), np.zeros((0, 2))
    if min(len(a.points), len(b.points)) > 1000:  # FLANN k-d trees: ~2× faster at this size
        matcher: Any = cv2.FlannBasedMatcher({"algorithm": 1, "trees": 4}, {"checks": 64})
    else:
        matcher = cv2.BFMatcher(cv2.NORM_L2)
    knn = matcher.knnMatch(a.descriptors, b.descriptors, k=2)
    best: dict[int, tuple[float, int]] = {}
    for pair in knn:
        if len(pair) < 2:
            continue
        m, n = pair
        if m.distance < ratio * n.distance:
            prev = best.get(m.trainIdx)
            if prev is None or m.distance < prev[0]:
                best[m.trainIdx] = (m.distance, m.queryIdx)
    if not best:
        return np.zeros((0, 2)), np.zeros((0, 2))
    tb = np.array(list(best.keys()))
    qa = np.array([v[1] for v in best.values()])
    return a.points[qa], b.points[tb]


@dataclass
class ReferenceView:
    """A calibrated reference view of the PTZ camera.

    Attributes
    ----------
    name : str
    image : ndarray
        Grey or BGR frame of this view.
    calibration : Calibration
        Its calibration.
    """

    name: str
    image: NDArray[Any]
    calibration: Calibration
    _features: Features | None = field(default=None, repr=False)

    def features(self, max_features: int = 4000) -> Features:
        """SIFT features of the reference image (cached), undistorted with its lens model."""
        if self._features is None:
            f = sift_features(self.image, max_features)
            cal = self.calibration
            pts = undistort_pixels(f.points, cal.K, cal.dist) if np.any(cal.dist) else f.points
            self._features = Features(pts, f.descriptors)
        return self._features


@dataclass
class PTZMatch:
    """Result of matching a frame to the reference bank.

    Attributes
    ----------
    reference : str
        Chosen reference view.
    inliers : int
        RANSAC inliers of the chosen homography.
    runner_up : str or None
        Second-best reference and its inliers.
    runner_up_inliers : int
    homography : ndarray, shape (3, 3)
        Frame pixels → reference (undistorted) pixels.
    calibration : Calibration
        Composed calibration of the new view (rotation about the reference's centre + zoom).
    homography_rms_px : float
        RMS transfer error of the inliers under the homography.
    model_rms_px : float
        RMS transfer error of the inliers under the rotation + zoom model.
    scores : dict
        Inliers per reference.
    """

    reference: str
    inliers: int
    runner_up: str | None
    runner_up_inliers: int
    homography: FloatArray
    calibration: Calibration
    homography_rms_px: float
    model_rms_px: float
    scores: dict[str, int]
    reference_calibration: Calibration

    def pixel_to_ground(self, uv: ArrayLike) -> FloatArray:
        """Seed's method: map frame pixels into the reference view by ``H``, then to the ground."""
        p = np.asarray(uv, dtype=float).reshape(-1, 1, 2)
        q = cv2.perspectiveTransform(p, self.homography).reshape(-1, 2)
        ref = self.reference_calibration
        if np.any(ref.dist):
            from pipeline.calibration.intrinsics import distort_pixels

            q = distort_pixels(q, ref.K, ref.dist)
        return ref.pixel_to_ground(q)


def _transfer_rms(H: FloatArray, pa: FloatArray, pb: FloatArray) -> float:
    q = cv2.perspectiveTransform(pa.reshape(-1, 1, 2), H).reshape(-1, 2)
    return float(np.sqrt(np.mean(np.sum((q - pb) ** 2, axis=1))))


def rotation_zoom_from_homography(
    H: ArrayLike, K_ref: ArrayLike, new_pp: tuple[float, float],
    pa: FloatArray | None = None, pb: FloatArray | None = None,
) -> tuple[float, FloatArray]:
    """Focal length of the new view and the relative rotation from ``H = K_ref R K_new⁻¹``.

    Parameters
    ----------
    H : array_like, shape (3, 3)
        New-view pixels → reference pixels.
    K_ref : array_like, shape (3, 3)
    new_pp : tuple of float
        Principal point of the new view (the image centre for PTZ cameras).
    pa, pb : ndarray, optional
        Inlier correspondences (new, reference) for the least-squares refinement.

    Returns
    -------
    f_new : float
    R_rel : ndarray, shape (3, 3)
        Rotation with ``x_ref ~ K_ref R_rel K_new⁻¹ x_new``.
    """
    Kr = np.asarray(K_ref, dtype=float)
    T = np.array([[1.0, 0, new_pp[0]], [0, 1.0, new_pp[1]], [0, 0, 1.0]])
    A = np.linalg.inv(Kr) @ np.asarray(H, dtype=float) @ T
    a1, a2, a3 = A[:, 0], A[:, 1], A[:, 2]
    f2 = float(a3 @ a3) / max(1e-300, 0.5 * float(a1 @ a1 + a2 @ a2))
    f = math.sqrt(f2)
    M = A @ np.diag([f, f, 1.0])
    U, _, Vt = np.linalg.svd(M)
    R = U @ Vt
    if np.linalg.det(R) < 0:
        R = -R
        U, _, Vt = np.linalg.svd(-M)
        R = U @ Vt
    if pa is not None and pb is not None and len(pa) >= 4:
        pr = np.asarray(pb, dtype=float)
        pn = np.asarray(pa, dtype=float)

        def resid(p: FloatArray) -> FloatArray:
            Rm = rotation_from_rvec(p[:3])
            fn = math.exp(p[3])
            Kn_inv = np.array([[1 / fn, 0, -new_pp[0] / fn], [0, 1 / fn, -new_pp[1] / fn], [0, 0, 1]])
            Hm = Kr @ Rm @ Kn_inv
            q = np.column_stack([pn, np.ones(len(pn))]) @ Hm.T
            return np.asarray((q[:, :2] / q[:, 2:3] - pr).ravel(), dtype=float)

        x0 = np.r_[rvec_from_rotation(R), math.log(f)]
        res = least_squares(resid, x0, loss="huber", f_scale=2.0)
        R = rotation_from_rvec(res.x[:3])
        f = math.exp(res.x[3])
    return f, R


class ReferenceBank:
    """Calibrated reference views and the recalibration of new PTZ frames.

    Parameters
    ----------
    views : sequence of ReferenceView
    min_inliers : int, default 30
        Refuse a match with fewer RANSAC inliers.
    ratio : float, default 0.75
        Lowe ratio.
    ransac_px : float, default 3.0
        RANSAC reprojection threshold (pixels).
    max_features : int, default 4000
    tie_fraction : float, default 0.9
        References with at least this fraction of the best inlier count are near-ties; among
        them the one needing the smallest rotation is chosen.
    """

    def __init__(
        self, views: Sequence[ReferenceView], *, min_inliers: int = 30, ratio: float = 0.75,
        ransac_px: float = 3.0, max_features: int = 4000, tie_fraction: float = 0.9,
    ) -> None:
        if not views:
            raise CalibrationError("the PTZ reference bank is empty")
        names = [v.name for v in views]
        if len(set(names)) != len(names):
            raise CalibrationError(f"duplicate reference names in {names}")
        self.views = list(views)
        self.min_inliers = int(min_inliers)
        self.ratio = float(ratio)
        self.ransac_px = float(ransac_px)
        self.max_features = int(max_features)
        self.tie_fraction = float(tie_fraction)

    def _homography(self, fa: Features, ref: ReferenceView) -> tuple[int, FloatArray | None, FloatArray, FloatArray]:
        pa, pb = match_features(fa, ref.features(self.max_features), self.ratio)
        if len(pa) < 4:
            return 0, None, pa, pb
        H, mask = cv2.findHomography(pa, pb, cv2.RANSAC, self.ransac_px, maxIters=5000,
                                     confidence=0.999)
        if H is None or mask is None:
            return 0, None, pa, pb
        inl = mask.ravel().astype(bool)
        return int(inl.sum()), np.asarray(H, dtype=float), pa[inl], pb[inl]

    def recalibrate(self, frame: NDArray[Any], *, image_size: tuple[int, int] | None = None) -> PTZMatch:
        """Match ``frame`` to the bank and compose its calibration.

        Parameters
        ----------
        frame : ndarray
            Grey or BGR image of the current view.
        image_size : tuple of int, optional
            Defaults to the frame's size.

        Returns
        -------
        PTZMatch

        Raises
        ------
        PTZMatchError
            When no reference reaches ``min_inliers`` RANSAC inliers.
        """
        h, w = frame.shape[:2]
        size = image_size or (int(w), int(h))
        fa = sift_features(frame, self.max_features)
        if len(fa.points) < self.min_inliers:
            raise PTZMatchError(
                f"only {len(fa.points)} SIFT features in the frame (need {self.min_inliers}); "
                "the view is too dark, blurred or featureless to recalibrate"
            )
        results = []
        for ref in self.views:
            n, H, pa, pb = self._homography(fa, ref)
            results.append((n, ref, H, pa, pb))
        results.sort(key=lambda r: -r[0])
        scores = {r[1].name: r[0] for r in results}
        best_n = results[0][0]
        if results[0][2] is None or best_n < self.min_inliers:
            raise PTZMatchError(
                f"best reference view {results[0][1].name!r} has only {best_n} RANSAC inliers "
                f"(need {self.min_inliers}); the camera points away from every reference view — "
                f"add a reference for this view (scores: {scores})"
            )
        pp = ((size[0] - 1) / 2.0, (size[1] - 1) / 2.0)
        # best by inliers; near-ties (a zoomed view inside several references) go to the
        # reference needing the smallest rotation (closest view, least extrapolation)
        chosen = None
        for cand in results:
            n, ref, H, pa, pb = cand
            if H is None or n < max(self.min_inliers, self.tie_fraction * best_n):
                continue
            f_new, R_rel = rotation_zoom_from_homography(H, ref.calibration.K, pp, pa, pb)
            angle = float(np.linalg.norm(rvec_from_rotation(R_rel)))
            if chosen is None or angle < chosen[0]:
                chosen = (angle, cand, f_new, R_rel)
        assert chosen is not None
        _, (n, ref, H, pa, pb), f_new, R_rel = chosen
        assert H is not None
        rc = ref.calibration
        R_new = R_rel.T @ rc.R
        C = rc.camera_center_local
        K_new = np.array([[f_new, 0, pp[0]], [0, f_new, pp[1]], [0, 0, 1.0]])
        Hm = rc.K @ R_rel @ np.linalg.inv(K_new)
        cal = Calibration(
            K=K_new, dist=np.zeros(5), rvec=rvec_from_rotation(R_new), tvec=-R_new @ C,
            origin=rc.origin, crs=rc.crs, image_size=size, ground=rc.ground,
            extra={"method": "ptz", "reference": ref.name, "inliers": n},
        )
        results = [r for r in results if r[1] is ref] + [r for r in results if r[1] is not ref]
        runner = results[1] if len(results) > 1 else None
        return PTZMatch(
            reference=ref.name, inliers=n, runner_up=runner[1].name if runner else None,
            runner_up_inliers=runner[0] if runner else 0, homography=H, calibration=cal,
            homography_rms_px=_transfer_rms(H, pa, pb), model_rms_px=_transfer_rms(Hm, pa, pb),
            scores=scores, reference_calibration=rc,
        )


class MotionDetector:
    """Detect that a (PTZ) camera moved relative to a frame.

    Tracks corners of the anchor frame with pyramidal Lucas–Kanade, fits a RANSAC
    homography (moving vehicles are outliers) and reports motion when the image corners
    move by more than ``threshold_px``.

    Parameters
    ----------
    anchor : ndarray
        Frame of the current (calibrated) view.
    threshold_px : float, default 2.0
        Corner displacement, in full-resolution pixels, that counts as a camera move.
    work_width : int, default 640
        Frames are downscaled to this width for speed.
    """

    def __init__(self, anchor: NDArray[Any], threshold_px: float = 2.0, work_width: int = 640) -> None:
        g = _gray(anchor)
        self.scale = min(1.0, work_width / g.shape[1])
        self.anchor = self._small(g)
        self.threshold_px = float(threshold_px)
        pts = cv2.goodFeaturesToTrack(self.anchor, 400, 0.01, 8)
        self.points = (np.zeros((0, 1, 2), np.float32) if pts is None else pts.astype(np.float32))
        self.size = g.shape[1], g.shape[0]

    def _small(self, g: NDArray[np.uint8]) -> NDArray[np.uint8]:
        if self.scale >= 1.0:
            return g
        return np.asarray(cv2.resize(g, None, fx=self.scale, fy=self.scale, interpolation=cv2.INTER_AREA))

    def displacement(self, frame: NDArray[Any]) -> float:
        """Largest image-corner displacement (full-resolution pixels) since the anchor frame.

        Returns ``inf`` when the view cannot be tracked at all (a large move).
        """
        if len(self.points) < 8:
            return float("inf")
        g = self._small(_gray(frame))
        nxt, st, _ = cv2.calcOpticalFlowPyrLK(self.anchor, g, self.points, None,
                                              winSize=(21, 21), maxLevel=4)
        ok = st.ravel().astype(bool)
        if ok.sum() < 8:
            return float("inf")
        H, mask = cv2.findHomography(self.points[ok], nxt[ok], cv2.RANSAC, 1.5)
        if H is None or mask is None or mask.sum() < 0.3 * ok.sum():
            return float("inf")
        w, h = self.anchor.shape[1], self.anchor.shape[0]
        corners = np.array([[[0, 0]], [[w - 1, 0]], [[0, h - 1]], [[w - 1, h - 1]]], np.float32)
        moved = cv2.perspectiveTransform(corners, H) - corners
        return float(np.max(np.linalg.norm(moved.reshape(-1, 2), axis=1)) / self.scale)

    def moved(self, frame: NDArray[Any]) -> bool:
        """Whether the camera moved by more than ``threshold_px`` since the anchor frame."""
        return self.displacement(frame) > self.threshold_px


__all__ = [
    "Features",
    "MotionDetector",
    "PTZMatch",
    "ReferenceBank",
    "ReferenceView",
    "match_features",
    "rotation_zoom_from_homography",
    "sift_features",
]
