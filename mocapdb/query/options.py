"""How to reconstruct: the table of reconstruction parameters and :class:`ReconstructOptions`.

:data:`RECONSTRUCT_PARAMS` is the one statement of every choice (its values and what each
means), range and default; :class:`ReconstructOptions` is validated against it and the
``reconstruct`` command builds its flags and ``--help`` from it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ..core.body import check_policy
from ..core.params import Param, validate

__all__ = ["RECONSTRUCT_PARAMS", "ReconstructOptions"]

#: Every reconstruction parameter but the condition policy, by name.
RECONSTRUCT_PARAMS: dict[str, Param] = {
    p.name: p
    for p in (
        Param(
            "method",
            "hybrid",
            "reconstruction method",
            {
                "hybrid": "the seed's: forearms and calves from the gyro, the rest from the match",
                "action-capture": "every limb bone copied from the time-aligned match (Fig. 10(b))",
            },
        ),
        Param(
            "trunk",
            "fusion",
            "trunk and head tilt",
            {
                "paper": "roll and pitch from the accelerometer, eqs (1)-(2)",
                "tilt": "the same over the full range",
                "fusion": "gyro and accelerometer fused",
            },
        ),
        Param(
            "trunk_yaw",
            "zero",
            "trunk and head yaw",
            {
                "zero": "none, as the seed",
                "gyro": "the fusion filter's swing about the vertical within strokes (fusion only)",
            },
        ),
        Param(
            "integrator",
            "exact",
            "forearm gyro integration",
            {"exact": "exponential map, renormalised", "paper": "first order, eqs (3)-(5)"},
        ),
        Param(
            "warp",
            "linear",
            "time warp of the match onto the segment",
            {"linear": "linear in phase", "dtw": "dynamic time warping of the gyro"},
        ),
        Param(
            "arm_frame",
            "trunk",
            "frame the upper arm and hand are copied in",
            {
                "trunk": "upper arm relative to the trunk, hand relative to the forearm",
                "global": "global rotations, as the seed",
            },
        ),
        Param("k", 1, "number of best matches blended by inverse distance", low=1, high=20, type=int),
        Param(
            "blend",
            0.15,
            "cross-fade after each segment boundary, s (0: the seed's raw result)",
            low=0,
            high=1,
            type=float,
        ),
        Param(
            "fps",
            100.0,
            "output frame rate, Hz (0 on the command line: the recording's)",
            low=1,
            high=1000,
            type=float,
            none_below=0,
        ),
        Param("height", 1.75, "height of the output skeleton, m", low=0.5, high=2.8, type=float),
        Param(
            "fill_saturated",
            True,
            "do not fill saturated wrist-gyro samples from the matched ground segment",
            type=bool,
            flag="--no-fill",
        ),
        Param(
            "calf_offset",
            "mean",
            "where the integrated calf angle is anchored",
            {"mean": "offset fitted over the whole match", "initial": "the match's first frame (the seed)"},
        ),
        Param(
            "forearm_start",
            "gravity",
            "the forearm's rotation at each segment start",
            {
                "gravity": "the match's, tilted to the wrist accelerometer's gravity at the glide",
                "match": "the match's, as the seed",
            },
        ),
        Param(
            "upper_arm",
            "copy",
            "how the upper arm follows the reconstructed forearm",
            {
                "copy": "copied from the match (the seed)",
                "elbow": "turned onto the forearm so the match's elbow angle holds (a consistent chain)",
            },
        ),
        Param(
            "legs",
            "hinge",
            "how legs are reconstructed",
            {
                "hinge": "thigh, calf and foot on the hip line's hinge (the seed)",
                "free": "three degrees of freedom: thigh and foot from the match, calf from the ankle gyro",
            },
        ),
        Param(
            "kick_scale",
            "match",
            "amplitude of the hinge legs' thigh and foot swing",
            {"match": "the match's (the seed)", "gyro": "scaled to the swimmer's own ankle hinge rate"},
        ),
        Param(
            "pool_length",
            None,
            "pool length, m, for the distance per stroke of each bout, taken as one length (0: none)",
            low=5,
            high=100,
            type=float,
            none_below=0,
        ),
        Param(
            "init_frame",
            "global",
            "frame of the forearm's initial rotation taken from the match",
            {
                "global": "as the match has it in the swim frame (the seed)",
                "trunk": "relative to the match's trunk, put on the swimmer's trunk",
            },
        ),
    )
}

_P = RECONSTRUCT_PARAMS


@dataclass(frozen=True)
class ReconstructOptions:
    """How to reconstruct, validated against :data:`RECONSTRUCT_PARAMS` (which says what
    each value means). ``policy`` maps a body part to the ground condition it is matched
    from (default :data:`~mocapdb.core.body.DEFAULT_POLICY`: arms standing, legs lying);
    ``fps`` None keeps the recording's rate."""

    method: str = _P["method"].default  # type: ignore[assignment]
    trunk: str = _P["trunk"].default  # type: ignore[assignment]
    trunk_yaw: str = _P["trunk_yaw"].default  # type: ignore[assignment]
    integrator: str = _P["integrator"].default  # type: ignore[assignment]
    warp: str = _P["warp"].default  # type: ignore[assignment]
    arm_frame: str = _P["arm_frame"].default  # type: ignore[assignment]
    k: int = _P["k"].default  # type: ignore[assignment]
    blend: float = _P["blend"].default  # type: ignore[assignment]
    policy: dict = field(default_factory=dict)
    fps: float | None = _P["fps"].default  # type: ignore[assignment]
    height: float = _P["height"].default  # type: ignore[assignment]
    fill_saturated: bool = _P["fill_saturated"].default  # type: ignore[assignment]
    calf_offset: str = _P["calf_offset"].default  # type: ignore[assignment]
    init_frame: str = _P["init_frame"].default  # type: ignore[assignment]
    forearm_start: str = _P["forearm_start"].default  # type: ignore[assignment]
    upper_arm: str = _P["upper_arm"].default  # type: ignore[assignment]
    legs: str = _P["legs"].default  # type: ignore[assignment]
    kick_scale: str = _P["kick_scale"].default  # type: ignore[assignment]
    pool_length: float | None = _P["pool_length"].default  # type: ignore[assignment]

    def __post_init__(self) -> None:
        validate(RECONSTRUCT_PARAMS.values(), self)
        object.__setattr__(self, "policy", check_policy(self.policy))

    def to_json(self) -> dict:
        """A JSON-serialisable dict."""
        return {
            "method": self.method,
            "trunk": self.trunk,
            "trunk_yaw": self.trunk_yaw,
            "integrator": self.integrator,
            "warp": self.warp,
            "arm_frame": self.arm_frame,
            "k": self.k,
            "blend_s": self.blend,
            "policy": self.policy,
            "fps": self.fps,
            "height_m": self.height,
            "fill_saturated": self.fill_saturated,
            "calf_offset": self.calf_offset,
            "init_frame": self.init_frame,
            "forearm_start": self.forearm_start,
            "upper_arm": self.upper_arm,
            "legs": self.legs,
            "kick_scale": self.kick_scale,
            "pool_length_m": self.pool_length,
        }
