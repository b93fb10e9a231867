"""Tunable parameters of the scanline trajectory engine.

:class:`EngineParams` is a frozen dataclass with bounds on every field, checked when it is
made, so that values coming from the API or a JSON file are validated before any processing
starts. It is plain Python (no pydantic: ``simt process`` starts 80 ms sooner without it) and
must stay importable without OpenCV.
"""

from __future__ import annotations

import math
import operator
from dataclasses import dataclass, field, fields
from typing import Any

from pipeline.errors import ParamsError

_TYPES: dict[str, type] = {"float": float, "int": int, "bool": bool}
#: field metadata key, the comparison that breaks the bound, how the bound reads
_BOUNDS = (("ge", operator.lt, ">="), ("gt", operator.le, ">"), ("le", operator.gt, "<="),
           ("lt", operator.ge, "<"))  # fmt: skip


def _f(
    default: Any,
    *,
    ge: float | None = None,
    gt: float | None = None,
    le: float | None = None,
    lt: float | None = None,
    description: str = "",
) -> Any:
    """A bounded field: ``ge``/``gt`` and ``le``/``lt`` are inclusive/exclusive bounds."""
    return field(
        default=default,
        metadata={"ge": ge, "gt": gt, "le": le, "lt": lt, "description": description},
    )


def _checked(name: str, kind: str, value: Any) -> Any:
    """``value`` as the field's type, or a ParamsError (ints are numbers, bools are not)."""
    want = _TYPES[kind]
    if want is bool:
        if isinstance(value, bool):
            return value
        raise ParamsError(f"{name}: expected true or false, got {value!r}")
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ParamsError(f"{name}: expected a number, got {value!r}")
    if not math.isfinite(value):
        raise ParamsError(f"{name}: expected a finite number, got {value!r}")
    if want is int:
        if isinstance(value, float) and not value.is_integer():
            raise ParamsError(f"{name}: expected a whole number, got {value!r}")
        return int(value)
    return float(value)


@dataclass(frozen=True, kw_only=True)
class EngineParams:
    """Parameters of STmap generation, preprocessing, strand detection and tracking.

    Times are given in seconds and converted to frames with the video's frame rate; pixel
    quantities are STmap rows (one row = one scanline pixel). Out-of-bounds, mistyped or
    inconsistent values raise :class:`~pipeline.errors.ParamsError` (a ``ValueError``);
    :meth:`from_dict` also rejects unknown names.
    """

    # --- time windows -------------------------------------------------------------------
    window_s: float = _f(120.0, ge=5.0, le=600.0, description="core length of a time window")
    window_splits: int = _f(
        1,
        ge=1,
        le=20,
        description="a clip of known length is cut into at least this many windows, so the first "
        "ones are analysed while decoding (faster on short clips, but each window boundary costs "
        "accuracy: 3 windows on 90 s scenes lost 6 points of time accuracy)",
    )
    min_window_s: float = _f(10.0, ge=2.0, le=600.0, description="... each at least this long")

    # --- Algorithm 1: static noise ------------------------------------------------------
    canny_low: int = _f(40, ge=1, le=500)
    canny_high: int = _f(110, ge=1, le=1000)
    noise_threshold: float = _f(
        0.75, gt=0.0, le=1.0, description="row edge density above which a row is static noise"
    )
    noise_horizon_s: float = _f(
        120.0,
        ge=0.0,
        le=3600.0,
        description="edge density is divided by at least this many seconds, so that a vehicle "
        "stopped for a shorter time can never be judged static",
    )
    noise_knn: int = _f(2, ge=1, le=16, description="non-noise neighbour rows averaged")
    noise_max_gap_rows: int = _f(
        12, ge=1, le=10000, description="wider static blocks are not replaced"
    )
    noise_memory_s: float = _f(600.0, ge=10.0, le=36000.0, description="decay of row statistics")

    occluder_fill: bool = _f(
        True,
        description="fill thin blocks of motionless rows inside moving traffic (a pole or mast "
        "arm hiding the road) from the rows around them",
    )
    occluder_max_rows: int = _f(24, ge=1, le=200, description="widest blind spot filled")
    occluder_max_frac: float = _f(
        0.05,
        ge=0.0,
        le=0.5,
        description="... or this fraction of the scanline, when wider (a pole near the camera)",
    )
    occluder_wide_frac: float = _f(
        0.2,
        ge=0.0,
        le=0.5,
        description="a wider blind spot, up to this fraction of the scanline, is filled when it "
        "stays motionless whenever the traffic around it moves (a pole close to the camera; a "
        "waiting car moves when its queue leaves)",
    )
    occluder_wide_max_rows: int = _f(
        100,
        ge=1,
        le=1000,
        description="... and at most this many rows: across a longer blind spot the filled "
        "rows invent the road (a queue waiting inside it smears into slow ghost strands)",
    )

    # --- Algorithm 2: shadows -----------------------------------------------------------
    shadow_enabled: bool = True
    shadow_mean: float = _f(
        255.0, ge=0.0, le=255.0, description="absolute cap of a shadow's 3x3 mean grey level"
    )
    shadow_mean_ratio: float = _f(
        0.75, gt=0.0, le=1.0, description="shadow mean must also be below ratio * row background"
    )
    shadow_floor_ratio: float = _f(
        0.45,
        ge=0.0,
        lt=1.0,
        description="a cast shadow keeps about half of the pavement's light or more; uniform "
        "areas darker than this ratio of the row background are dark vehicles",
    )
    shadow_variance: float = _f(12.0, ge=0.0, le=10000.0)
    shadow_ends_only: bool = _f(
        True,
        description="drop only the shadow pixels that reach a strand's end along the scanline "
        "(a cast shadow lies ahead of or behind a vehicle); a dark stretch between body pixels "
        "is part of the vehicle",
    )
    shadow_max_strand_frac: float = _f(
        0.5, ge=0.0, le=1.0, description="a strand with more shadow pixels is a dark vehicle"
    )

    # --- Algorithm 3: histogram background ------------------------------------------------
    bg_memory_s: float = _f(300.0, ge=5.0, le=36000.0, description="decay of row histograms")
    bg_valley_frac: float = _f(0.08, gt=0.0, lt=1.0)
    bg_min_halfwidth: int = _f(10, ge=1, le=128)
    bg_max_halfwidth: int = _f(40, ge=1, le=255)
    bg_spatial_vote: bool = _f(
        False, description="prefer the row mode shared by neighbouring rows (long queues)"
    )
    bg_segment_cap_s: float = _f(
        2.0,
        ge=0.0,
        le=600.0,
        description="a constant stretch of a row counts at most this long in its histogram "
        "(a waiting queue is one stretch); 0 disables",
    )
    bg_segment_jump: int = _f(12, ge=1, le=255, description="grey jump that cuts a stretch")
    illumination_correction: bool = True

    # --- chroma cue (ours) ----------------------------------------------------------------
    chroma: bool = _f(
        True,
        description="also sample the chroma planes: a blue, red or green car can have the "
        "luma of the pavement, never its chroma (|U-128|+|V-128| gets its own row "
        "background and time differencing, OR-ed into the colour and motion features)",
    )
    chroma_min_halfwidth: int = _f(6, ge=1, le=128)
    chroma_max_halfwidth: int = _f(30, ge=1, le=255)
    chroma_diff_threshold: int = _f(10, ge=1, le=255)

    # --- equation (2): time differencing ------------------------------------------------
    diff_dt: int = _f(2, ge=1, le=30)
    diff_threshold: int = _f(10, ge=1, le=255)

    # --- fusion and strand cleaning -----------------------------------------------------
    close_rows: int = _f(9, ge=1, le=101, description="vertical closing of strands (rows)")
    min_blob_area: int = _f(60, ge=0, le=100000)
    crossing_max_s: float = _f(4.0, ge=0.0, le=30.0)
    crossing_max_progress_px: float = _f(12.0, ge=0.0, le=1000.0)
    crossing_max_rows_frac: float = _f(0.5, gt=0.0, le=1.0)
    crossing_entry_deep_frac: float = _f(
        0.15,
        ge=0.0,
        le=1.0,
        description="a short, non-progressing blob at the first point whose front is this far "
        "into the scanline (share of its length) from its first column on is traffic crossing "
        "there, not a vehicle coming in (0: such blobs are kept)",
    )

    # --- tracking -----------------------------------------------------------------------
    min_vehicle_px: int = _f(6, ge=1, le=500)
    vmax_px_per_frame: float = _f(80.0, gt=0.0, le=500.0)
    gate_back_px: float = _f(8.0, ge=0.0, le=200.0)
    gate_fwd_px: float = _f(16.0, ge=0.0, le=200.0)
    track_beta: float = _f(0.15, gt=0.0, le=1.0, description="velocity gain of the tracker")
    max_decel_frac: float = _f(
        0.15,
        gt=0.0,
        le=1.0,
        description="largest drop of a tracked speed per frame, as a fraction of the speed "
        "(braking at a few m/s^2; 1 = no limit)",
    )
    max_gap_s: float = _f(1.0, ge=0.0, le=30.0, description="occlusion bridged while moving")
    max_stop_s: float = _f(240.0, ge=0.0, le=3600.0, description="stop bridged when halted")
    max_unseen_stop_s: float = _f(
        10.0, ge=0.0, le=3600.0, description="a halted track without any strand under it ends"
    )
    birth_zone_frac: float = _f(0.35, gt=0.0, le=1.0)
    start_birth_s: float = _f(1.0, ge=0.0, le=60.0)
    entry_trace_s: float = _f(
        3.0,
        ge=0.0,
        le=30.0,
        description="a new track's front is traced back through the first rows for up to this "
        "long, to where its strand came in (0: off)",
    )
    follow_leader_s: float = _f(
        4.0,
        ge=0.0,
        le=10.0,
        description="a track first measured inside the scanline gets its entry from the track "
        "it follows (Newell's car-following shift, fitted on its first seconds of this length "
        "and accepted when tight; 0: off)",
    )
    passage_edge_px: float = _f(
        6.0,
        ge=0.0,
        le=1000.0,
        description="a reported track must come in at the scanline's first point or leave at "
        "its last (within this many pixels), unless the clip's first or last second cuts it: a "
        "track that does neither is a fragment (part of a vehicle tracked twice, a track that "
        "slid off its vehicle). 0: off, for scanlines that vehicles may join or leave midway",
    )
    confirm_frames: int = _f(5, ge=1, le=100)
    min_track_progress_frac: float = _f(0.25, ge=0.0, le=1.0)
    min_headway_s: float = _f(
        1.0,
        ge=0.0,
        le=5.0,
        description="a track following another one of its scanline by less than this time "
        "headway is an inner edge of that vehicle (0 disables)",
    )
    inner_own_frac: float = _f(
        0.7,
        ge=0.0,
        le=1.0,
        description="...and it was measured outside the leader's strand in less than this "
        "fraction of its moving frames",
    )
    min_own_frac: float = _f(
        0.0,
        ge=0.0,
        le=1.0,
        description="a moving track must be measured outside its leader's strand at least "
        "this often (else it is an inner edge of the leader)",
    )
    exit_margin_px: float = _f(3.0, ge=0.0, le=100.0)
    hidden_exit: bool = _f(
        True,
        description="a track that reaches the hidden last stretch of its scanline (a pole over "
        "the exit, as the hidden_exit warning says) has left; its tail is extrapolated to the "
        "last point",
    )
    inner_births: bool = _f(
        True,
        description="with a calibrated camera: a front hidden in the moving strand of the "
        "vehicle ahead starts a track when no track is within inner_spacing_m",
    )
    inner_spacing_m: float = _f(14.0, gt=0.0, le=100.0)
    inner_leader_v_px: float = _f(
        1.0, ge=0.0, le=100.0, description="the vehicle ahead must move at least this fast"
    )
    moving_min_spacing_m: float = _f(
        3.0,
        ge=0.0,
        le=20.0,
        description="with a calibrated camera: driving fronts of one lane closer than this on "
        "the ground (front to front, less than the shortest car) are one vehicle (0: off; "
        "motorcycles riding staggered in one lane would be merged)",
    )
    moving_min_headway_s: float = _f(
        0.15,
        ge=0.0,
        le=3.0,
        description="...plus the road the pair drives in this time (no driver follows that "
        "close: at 10 m/s fronts under 3 + 1.5 m apart are one vehicle; 0: speed-blind)",
    )
    standing_min_spacing_m: float = _f(
        4.5,
        ge=0.0,
        le=20.0,
        description="with a calibrated camera: waiting fronts of one lane closer than this on "
        "the ground are one vehicle (0: off)",
    )
    covered_entry_s: float = _f(
        5.0,
        ge=0.0,
        le=600.0,
        description="a late track nobody lost upstream is kept when it drives out and, at its "
        "birth, a front that had not moved for this long stood in the birth zone behind it "
        "(it came out from behind a vehicle standing over the entry; 0: off)",
    )
    late_births: bool = _f(
        True,
        description="a moving strand nobody claims may start a track beyond the birth zone "
        "(its front was lost in clutter near the entry)",
    )
    ground_extrapolation: bool = _f(
        True,
        description="with a calibrated camera: a track's head is extrapolated back to the first "
        "point at a constant speed on the ground, not in rows (a far row covers more road)",
    )
    edge_fronts: bool = _f(
        True,
        description="Canny edges inside a strand are candidate fronts of a vehicle hidden in "
        "the strand of the one ahead (touching strands in dense platoons)",
    )
    subpixel_fronts: bool = _f(
        True,
        description="measured fronts are moved onto the strongest grey-level edge within two "
        "rows of the leading edge they imply, to a fraction of a pixel "
        "(pipeline.strands.subpixel_fronts): a run end that slides by a row or two along the "
        "far field is a speed error of several per cent",
    )

    # --- adjacent-lane de-duplication ---------------------------------------------------
    dedup_enabled: bool = True
    dedup_along_frac: float = _f(
        0.04, gt=0.0, le=0.5, description="along-lane offset of locked fronts, of the diagonal"
    )
    dedup_lateral_frac: float = _f(
        0.08, gt=0.0, le=0.5, description="max gap between the two scanlines, of the diagonal"
    )
    dedup_rigid_frac: float = _f(
        0.015,
        gt=0.0,
        le=0.5,
        description="max standard deviation of the image offset between the locked fronts of "
        "an invader and its vehicle (one rigid body), of the diagonal",
    )
    dedup_body_frac: float = _f(
        0.7,
        gt=0.0,
        le=1.0,
        description="with a calibrated camera: a track is the body of the neighbour lane's "
        "vehicle when its front pixel looks through that vehicle's body box in at least this "
        "fraction of the moving frames (replaces the rigid-offset test)",
    )
    dedup_loose_along_frac: float = _f(
        0.08,
        ge=0.0,
        le=0.5,
        description="with a calibrated camera: a second pass for fronts locked up to this far "
        "apart along the lane (of the diagonal; a tall vehicle near the camera), decided by the "
        "body test and the rigid offset together (0: off)",
    )
    dedup_body_length_m: float = _f(10.0, gt=0.0, le=30.0)
    dedup_body_width_m: float = _f(2.2, gt=0.0, le=5.0)
    dedup_body_height_m: float = _f(3.8, gt=0.0, le=6.0)
    dedup_overlap: float = _f(0.8, gt=0.0, le=1.0)
    dedup_strength_ratio: float = _f(1.0, gt=0.0, le=1.0)

    # --- outputs ------------------------------------------------------------------------
    stmap_max_cols: int = _f(8000, ge=100, le=100000, description="width cap of STmap PNGs")

    def __post_init__(self) -> None:
        for f in fields(self):
            value = _checked(f.name, str(f.type), getattr(self, f.name))
            for key, violates, text in _BOUNDS:
                bound = f.metadata.get(key)
                if bound is not None and violates(value, bound):
                    raise ParamsError(f"{f.name} must be {text} {bound}, got {value!r}")
            object.__setattr__(self, f.name, value)
        if self.canny_low >= self.canny_high:
            raise ParamsError("canny_low must be smaller than canny_high")
        if self.bg_min_halfwidth > self.bg_max_halfwidth:
            raise ParamsError("bg_min_halfwidth must not exceed bg_max_halfwidth")
        if self.chroma_min_halfwidth > self.chroma_max_halfwidth:
            raise ParamsError("chroma_min_halfwidth must not exceed chroma_max_halfwidth")

    @classmethod
    def from_dict(cls, values: Any) -> EngineParams:
        """Parameters from a JSON object of overrides (unknown names are an error)."""
        if not isinstance(values, dict):
            raise ParamsError(
                f"engine parameters must be a JSON object, got {type(values).__name__}"
            )
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ParamsError(f"unknown engine parameter(s): {', '.join(map(str, unknown))}")
        return cls(**values)

    def as_dict(self) -> dict[str, Any]:
        """All parameters by name."""
        return {f.name: getattr(self, f.name) for f in fields(self)}
