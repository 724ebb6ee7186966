"""The key poses of the synthetic swimmer's strokes: per style, the arm cycle's key poses
(shoulder sweep, sweep-plane tilt, humeral twist, elbow and wrist flexion, degrees, at
phases of the cycle), and the breaststroke's whip kick. :mod:`.swimmer` runs smooth
periodic curves through them."""

from __future__ import annotations

__all__ = ["ARM_KEYS", "GLIDE_PHASE", "WHIP_KEYS"]


#: The arm phase in the middle of the glide of the key poses below.
GLIDE_PHASE = 0.06


# Key poses of the arm cycle per style: phase u → (sweep ψ, plane tilt, humeral twist τ,
# elbow flexion κ, wrist flexion η), degrees. ψ runs negative through the front of the
# body (crawl, butterfly, breaststroke) and positive through the back (backstroke);
# "wrap" is ψ's change over one cycle (−360 for a full windmill). The tilt turns the
# sweep plane about the long axis; its sign flips between the pull and the recovery
# half so that both swing outwards (at ψ = 0 or ±180° the tilt changes nothing).
ARM_KEYS: dict[str, tuple[float, list[tuple[float, float, float, float, float, float]]]] = {
    "crawl": (
        -360.0,
        [  # u,     ψ,   tilt, τ,   κ,   η
            (0.00, -8, 5, 0, 10, 10),  # glide: arm stretched forward, held still
            (0.12, -11, 5, 4, 14, 12),
            (0.27, -45, 10, 30, 60, 25),  # catch: high elbow
            (0.42, -95, 12, 35, 90, 20),  # pull: arm under the shoulder
            (0.56, -150, 12, 25, 40, -10),  # push
            (0.66, -190, -30, 40, 40, -5),  # exit
            (0.80, -262, -55, 35, 70, 0),  # recovery: elbow high, arm out to the side
            (0.92, -330, -25, 20, 35, 5),  # entry
        ],
    ),
    "backstroke": (
        360.0,
        [
            (0.00, 8, 5, 0, 5, 0),  # glide: arm overhead in the water
            (0.10, 11, 6, 8, 8, 3),
            (0.25, 45, 10, 80, 80, 20),  # catch
            (0.40, 95, 10, 90, 90, 20),  # pull, elbow bent
            (0.55, 160, 10, 50, 30, -10),  # push
            (0.65, 190, 10, 0, 5, 0),  # exit at the hip
            (0.80, 270, 5, -60, 5, 0),  # straight-arm recovery over the face
            (0.92, 335, 5, -20, 5, 0),
        ],
    ),
    "breaststroke": (
        0.0,
        [
            (0.00, 0, 60, 0, 5, 0),  # glide: arms forward together
            (0.30, -3, 60, 5, 5, 0),
            (0.45, -35, 75, 30, 30, 20),  # out-sweep
            (0.60, -75, 45, 50, 110, 30),  # in-sweep: hands under the chest
            (0.70, -60, 30, 40, 120, 10),
            (0.85, -15, 45, 10, 40, -10),  # recovery: hands shoot forward
        ],
    ),
    "butterfly": (
        -360.0,
        [
            (0.00, -8, 10, 0, 10, 10),  # glide
            (0.10, -11, 12, 4, 14, 12),
            (0.25, -45, 25, 40, 70, 25),  # catch, hands wide
            (0.40, -95, 15, 40, 90, 20),  # keyhole pull
            (0.55, -155, 10, 15, 30, -15),  # push
            (0.65, -195, -60, 30, 20, -5),  # exit
            (0.80, -270, -75, 40, 20, 0),  # low, wide straight-arm recovery
            (0.92, -335, -40, 10, 15, 5),
        ],
    ),
}


# Whip kick key poses (breaststroke): phase u → (hip hinge β, knee κ, foot β, abduction).
WHIP_KEYS = [
    (0.00, -2, 5, 80, 0),
    (0.60, -2, 5, 80, 0),
    (0.72, -20, 70, 60, 10),
    (0.82, -35, 120, 15, 25),  # heels to the buttocks, feet turned out
    (0.92, -12, 40, 10, 20),  # drive back and round
    (0.97, -4, 10, 60, 5),
]
