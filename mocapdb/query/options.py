"""How to reconstruct: the table of reconstruction parameters and :class:`ReconstructOptions`.

:data:`RECONSTRUCT_PARAMS` is the one statement of every choice (its values and what each
means), range and default; :class:`ReconstructOptions` is validated against it and the
``reconstruct`` command builds its flags and ``--help`` from it.
"""

from __future__ import annotations

from dataclasses import field

from ..core.body import check_policy
from ..core.params import Param, attributes_doc, options_class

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
                "hybrid": (
                    "as Takahashi & Kuriyama 2011: forearms and calves from the gyro, the rest from the match"
                ),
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
                "zero": "none, as Takahashi & Kuriyama 2011",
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
                "global": "global rotations, as Takahashi & Kuriyama 2011",
            },
        ),
        Param("k", 1, "number of best matches blended by inverse distance", low=1, high=20, type=int),
        Param(
            "blend",
            0.15,
            "cross-fade after each segment boundary, s (0: Takahashi & Kuriyama 2011's raw result)",
            low=0,
            high=1,
            type=float,
            json="blend_s",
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
        Param(
            "height", 1.75, "height of the output skeleton, m", low=0.5, high=2.8, type=float, json="height_m"
        ),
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
            {
                "mean": "offset fitted over the whole match",
                "initial": "the match's first frame (Takahashi & Kuriyama 2011)",
            },
        ),
        Param(
            "forearm_start",
            "auto",
            "the forearm's rotation at each segment start",
            {
                "auto": "per segment: the match's where its confidence is at least 0.5, else gravity's",
                "gravity": "the match's, tilted to the wrist accelerometer's gravity at the glide",
                "match": "the match's, as Takahashi & Kuriyama 2011",
            },
        ),
        Param(
            "upper_arm",
            "auto",
            "how the upper arm follows the reconstructed forearm",
            {
                "auto": "per segment: copied where the match's confidence is at least 0.5, else elbow",
                "copy": "copied from the match (Takahashi & Kuriyama 2011)",
                "elbow": "turned onto the forearm so the match's elbow angle holds (a consistent chain)",
            },
        ),
        Param(
            "legs",
            "hinge",
            "how legs are reconstructed",
            {
                "hinge": "thigh, calf and foot on the hip line's hinge (Takahashi & Kuriyama 2011)",
                "free": "three degrees of freedom: thigh and foot from the match, calf from the ankle gyro",
            },
        ),
        Param(
            "kick_scale",
            "match",
            "amplitude of the hinge legs' thigh and foot swing",
            {
                "match": "the match's (Takahashi & Kuriyama 2011)",
                "gyro": "scaled to the swimmer's own ankle hinge rate",
            },
        ),
        Param(
            "pool_length",
            None,
            "pool length, m, for the distance per stroke of each bout, taken as one length (0: none)",
            low=5,
            high=100,
            type=float,
            none_below=0,
            json="pool_length_m",
        ),
        Param(
            "init_frame",
            "global",
            "frame of the forearm's initial rotation taken from the match",
            {
                "global": "as the match has it in the swim frame (Takahashi & Kuriyama 2011)",
                "trunk": "relative to the match's trunk, put on the swimmer's trunk",
            },
        ),
    )
}


class ReconstructOptions(
    options_class(
        "ReconstructOptions",
        RECONSTRUCT_PARAMS,
        "How to reconstruct, validated against :data:`RECONSTRUCT_PARAMS`.",
        extra=[("policy", dict, field(default_factory=dict))],
        module=__name__,
    )
):
    """How to reconstruct, validated against :data:`RECONSTRUCT_PARAMS` (which says what
    each value means; ``help(ReconstructOptions)`` lists them). ``policy`` maps a body
    part to the ground condition it is matched from (default
    :data:`~mocapdb.core.body.DEFAULT_POLICY`: arms standing, legs lying); ``fps`` None
    keeps the recording's rate."""

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "policy", check_policy(self.policy))


ReconstructOptions.__doc__ = f"{ReconstructOptions.__doc__}\n\n{attributes_doc(RECONSTRUCT_PARAMS)}"
