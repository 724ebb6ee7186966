"""A parametric swimmer: strokes × conditions × subjects → motion with true labels.

Kinematics on the canonical skeleton (see :mod:`mocapdb.core.skeleton`), at any frame rate:

* **Arms** follow a cycle phase ``u`` in [0, 1) that starts at the glide (arm stretched
  forward, the slowest moment, where the seed segments). Per style, periodic splines
  through key poses give the shoulder sweep ``ψ`` (degrees, in a sweep plane through the
  body's long axis, tilted outwards by ``tilt``), humeral twist ``τ``, elbow flexion
  ``κ`` and wrist flexion ``η``. Crawl and backstroke arms alternate half a cycle apart;
  breaststroke and butterfly arms move together.
* **Trunk**: body roll about the long axis following the arm cycle (crawl and
  backstroke), pitch undulation (breaststroke, butterfly). Supine for backstroke.
* **Head**: breathing turns every ``breath_every`` strokes (crawl), lifts (breaststroke,
  butterfly).
* **Legs**: hinge angles about the hip axis (:data:`~mocapdb.core.skeleton.HINGE_AXIS`):
  flutter kick with ``kick_beats`` beats per arm cycle (crawl, backstroke), dolphin
  kick (butterfly), whip kick with hip abduction (breaststroke).
* **Variability**: per-cycle jitter in period and amplitude, left/right asymmetry,
  subject anthropometrics.

On the ground the arm cycle is mimed, not swum: its timing within the cycle is warped and
its elbow bends less (:data:`MIME_PHASE_SHIFT`, :data:`MIME_ELBOW`), the differences the
seed gives for the action-capture baseline's errors.

Conditions (DESIGN.md) are expressed as the motion capture records them, in a Y-up
world with an arbitrary heading: ``underwater`` (the true swim in the swim frame, moving
forward), ``lying`` (prone on a table: roll suppressed, arm pull truncated by the
table), ``hanging`` (prone in a harness: roll damped, yaw swing as a reaction to the
arms), ``standing`` (vertical, free trunk roll, legs still).

Truth labels come from the noise-free kinematics: per arm, the time of the forearm's
angular-speed minimum (speed averaged over 40 ms) in each glide; per leg, the time the
calf's hinge angular velocity crosses from negative to positive (start of the kick up)
in each kick cycle.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import PchipInterpolator

from ..core.body import CONDITIONS, STROKES
from ..core.filters import moving_average
from ..core.rotations import (
    quat_apply,
    quat_between,
    quat_conj,
    quat_exp,
    quat_identity,
    quat_mul,
    vec_dot,
    vec_norm,
)
from ..core.skeleton import BONE_INDEX, BONES, FORWARD, HINGE_AXIS, LATERAL, UP, Motion, Skeleton
from ..signals.segment import kick_up_starts
from ..signals.simulate import bone_angular_velocity
from .keys import ARM_KEYS, GLIDE_PHASE, WHIP_KEYS

__all__ = [
    "CONDITIONS",
    "STYLES",
    "Labels",
    "SwimParams",
    "SynthClip",
    "synthesize",
]

Array = NDArray[np.float64]

STYLES: tuple[str, ...] = tuple(STROKES)  #: the strokes the swimmer plays
_X, _Y, _Z = FORWARD, UP, LATERAL
#: How a mimed (ground) arm cycle differs from the swum one: a phase warp
#: u → u + s·(sin 2π(u − ¼) + 1)/2π, which leaves the glide's pace alone, hurries the
#: catch and pull and slows the recovery, and elbow, twist and wrist amplitudes scaled down.
MIME_PHASE_SHIFT = 0.2
MIME_ELBOW = 0.8


@dataclass(frozen=True)
class SwimParams:
    """Parameters of one synthetic swimmer and stroke (angles in degrees).

    Attributes:
        style: one of :data:`STYLES`.
        stroke_rate: arm cycles per minute (one cycle = one stroke of each arm).
        roll_deg: peak trunk roll each side (crawl, backstroke).
        elbow_bend_deg: peak elbow flexion in the pull.
        kick_beats: leg beats (down-kicks of either leg) per arm cycle.
        kick_amp_deg: peak thigh swing about the hip axis.
        knee_bend_deg: peak knee flexion in a flutter or dolphin kick.
        breath_every: strokes between breaths (crawl; 0 = no breathing turns).
        asymmetry: left arm amplitudes × (1 + asymmetry), right × (1 − asymmetry).
        period_jitter: relative standard deviation of each cycle's period.
        amp_jitter: relative standard deviation of each cycle's amplitudes.
        speed: mean forward speed underwater, m/s.
        lying_roll: the share of the roll kept when miming lying on a table (the real CMU
            take 126_11 rolls -41° to +25° lying; the default keeps a tenth).
        glide: how much longer the glide lasts, 0–0.8: each arm's phase runs at
            ``1 − glide·cos(2π(u − u_glide))`` of its mean rate, slowest in the glide.
        height: standing height, m.
        proportions: segment proportions of height (see :meth:`Skeleton.from_height`).
    """

    style: str = "crawl"
    stroke_rate: float = 40.0
    roll_deg: float = 40.0
    elbow_bend_deg: float = 95.0
    kick_beats: int = 6
    kick_amp_deg: float = 8.0
    knee_bend_deg: float = 30.0
    breath_every: int = 3
    asymmetry: float = 0.0
    period_jitter: float = 0.03
    amp_jitter: float = 0.05
    speed: float = 1.5
    lying_roll: float = 0.1
    glide: float = 0.0
    height: float = 1.75
    proportions: tuple[tuple[str, float], ...] = field(default=())

    def __post_init__(self) -> None:
        checks = [
            (self.style in STYLES, f"style must be one of {', '.join(STYLES)}, got {self.style!r}"),
            (
                10 <= self.stroke_rate <= 80,
                f"stroke_rate must be 10–80 cycles/min, got {self.stroke_rate}",
            ),
            (0 <= self.roll_deg <= 70, f"roll_deg must be 0–70, got {self.roll_deg}"),
            (0 <= self.lying_roll <= 1, f"lying_roll must be 0–1, got {self.lying_roll}"),
            (0 <= self.glide <= 0.8, f"glide must be 0–0.8, got {self.glide}"),
            (
                0 <= self.elbow_bend_deg <= 140,
                f"elbow_bend_deg must be 0–140, got {self.elbow_bend_deg}",
            ),
            (
                self.kick_beats in (0, 2, 4, 6, 8),
                f"kick_beats must be 0, 2, 4, 6 or 8, got {self.kick_beats}",
            ),
            (0 <= self.kick_amp_deg <= 45, f"kick_amp_deg must be 0–45, got {self.kick_amp_deg}"),
            (
                0 <= self.knee_bend_deg <= 90,
                f"knee_bend_deg must be 0–90, got {self.knee_bend_deg}",
            ),
            (
                self.breath_every in (0, 2, 3, 4, 5),
                f"breath_every must be 0, 2, 3, 4 or 5, got {self.breath_every}",
            ),
            (
                -0.3 <= self.asymmetry <= 0.3,
                f"asymmetry must be in [-0.3, 0.3], got {self.asymmetry}",
            ),
            (
                0 <= self.period_jitter <= 0.15,
                f"period_jitter must be 0–0.15, got {self.period_jitter}",
            ),
            (0 <= self.amp_jitter <= 0.2, f"amp_jitter must be 0–0.2, got {self.amp_jitter}"),
            (0 <= self.speed <= 3, f"speed must be 0–3 m/s, got {self.speed}"),
            (1.2 <= self.height <= 2.3, f"height must be 1.2–2.3 m, got {self.height}"),
        ]
        for ok, msg in checks:
            if not ok:
                raise ValueError(msg)

    @classmethod
    def for_style(cls, style: str, **overrides) -> SwimParams:
        """Realistic defaults for ``style``, with ``overrides``."""
        defaults = {
            "crawl": {},
            "backstroke": {"stroke_rate": 42.0, "roll_deg": 40.0, "breath_every": 0, "speed": 1.3},
            "breaststroke": {"stroke_rate": 32.0, "roll_deg": 0.0, "breath_every": 0, "speed": 1.1},
            "butterfly": {
                "stroke_rate": 48.0,
                "roll_deg": 0.0,
                "breath_every": 0,
                "kick_beats": 4,
                "kick_amp_deg": 12.0,
                "knee_bend_deg": 40.0,
            },
        }
        if style not in defaults:
            raise ValueError(f"style must be one of {', '.join(STYLES)}, got {style!r}")
        return cls(style=style, **{**defaults[style], **overrides})

    def skeleton(self) -> Skeleton:
        """The subject's skeleton."""
        return Skeleton.from_height(self.height, **dict(self.proportions))


@dataclass(frozen=True)
class Labels:
    """True segment boundaries of a synthetic clip, seconds.

    ``arms`` and ``legs`` map a body part (``l_arm``, ``r_arm``, ``l_leg``, ``r_leg``) to
    boundary times: glide minima for arms, starts of the kick up for legs.
    """

    arms: dict[str, list[float]]
    legs: dict[str, list[float]]
    stroke_rate: float
    kick_rate: float

    def to_json(self) -> dict:
        """A JSON-serialisable dict."""
        return {
            "arms": self.arms,
            "legs": self.legs,
            "stroke_rate_cpm": self.stroke_rate,
            "kick_rate_cpm": self.kick_rate,
        }


@dataclass(frozen=True, eq=False)
class SynthClip:
    """A synthetic clip: motion, true labels, and what made it."""

    motion: Motion
    labels: Labels
    params: SwimParams
    condition: str
    subject: str
    seed: int


# ---------------------------------------------------------------------------- helpers


def _periodic(u: Array, keys: list[tuple], column: int, wrap: float = 0.0) -> Array:
    """Periodic shape-preserving (PCHIP, C¹) curve through key poses, at phases ``u``.

    PCHIP rather than a C² spline: it holds the slow glide slow instead of ringing
    through it."""
    knots = np.array([k[0] for k in keys])
    vals = np.array([k[column] for k in keys], dtype=np.float64)
    # three periods of knots so the middle one is periodic, trend ``wrap`` per cycle
    x = np.concatenate([knots - 1.0, knots, knots + 1.0, [2.0]])
    y = np.concatenate([vals - wrap, vals, vals + wrap, [vals[0] + 2 * wrap]])
    curve = PchipInterpolator(x, y)
    whole = np.floor(u)
    return curve(u - whole) + wrap * whole


def _rot(axis: Array, degrees: Array) -> Array:
    """Quaternions (T, 4) rotating by ``degrees`` (T,) about unit ``axis`` ((3,) or (T, 3))."""
    return quat_exp(np.radians(degrees)[:, None] * axis)


def _bump(x: Array, centre: Array, half_width: float) -> Array:
    """Raised cosine of unit height centred at each of ``centre`` (phases)."""
    out = np.zeros_like(x)
    for c in centre:
        d = np.abs(x - c)
        out = np.maximum(out, np.where(d < half_width, 0.5 * (1 + np.cos(np.pi * d / half_width)), 0.0))
    return out


def _cycle_phase(t: Array, period: float, jitter: float, rng: np.random.Generator) -> tuple[Array, Array]:
    """Arm-cycle phase θ(t) (monotone, C¹) with jittered cycle periods, and the per-cycle
    knot times."""
    n_cycles = int(np.ceil((t[-1] - t[0]) / period)) + 3
    periods = period * np.clip(1 + jitter * rng.standard_normal(n_cycles), 0.7, 1.3)
    start = t[0] - rng.uniform(0.2, 0.8) * period
    knots = start + np.concatenate([[0.0], np.cumsum(periods)])
    theta = PchipInterpolator(knots, np.arange(knots.size, dtype=np.float64))(t)
    return theta, knots


def _per_cycle(theta: Array, jitter: float, rng: np.random.Generator) -> Array:
    """A smooth amplitude factor ~1 ± jitter, changing cycle to cycle."""
    n = int(np.ceil(theta.max())) + 3
    vals = 1 + jitter * rng.standard_normal(n)
    return PchipInterpolator(np.arange(n) - 1.0, vals)(theta)


# ------------------------------------------------------------------------- synthesis


def synthesize(
    params: SwimParams | None = None,
    condition: str = "underwater",
    seconds: float = 20.0,
    fps: float = 120.0,
    seed: int = 0,
    subject: str = "S01",
    heading_deg: float | None = None,
) -> SynthClip:
    """One synthetic clip of ``seconds`` at ``fps`` (see the module doc).

    ``heading_deg`` is the capture's yaw about the vertical for the ground conditions
    (default: drawn from the seed); the underwater swim is in the swim frame.
    """
    params = params or SwimParams()
    if condition not in CONDITIONS:
        raise ValueError(f"condition must be one of {', '.join(CONDITIONS)}, got {condition!r}")
    if not (1.0 <= seconds <= 3600):
        raise ValueError(f"seconds must be 1–3600, got {seconds}")
    if not (10 <= fps <= 1000):
        raise ValueError(f"fps must be 10–1000, got {fps}")
    rng = np.random.default_rng(seed)
    n = int(round(seconds * fps))
    t = np.arange(n) / fps
    period = 60.0 / params.stroke_rate
    theta, _ = _cycle_phase(t, period, params.period_jitter, rng)
    amp = _per_cycle(theta, params.amp_jitter, rng)
    q = np.empty((n, len(BONES), 4))
    base, trunk = _trunk(params, condition, theta, amp)
    q[:, BONE_INDEX["trunk"]] = trunk
    q[:, BONE_INDEX["head"]] = _head(params, theta, trunk)
    _arms(q, params, condition, theta, amp, trunk)
    kick_cycles = _kick_cycles(params)
    _legs(q, params, condition, theta, amp, base, trunk, kick_cycles)
    world, root = _world(params, condition, theta, amp, fps, heading_deg, rng)
    q = quat_mul(world[:, None], q)
    root = quat_apply(world, root) if condition != "underwater" else root
    motion = Motion(
        t=t,
        rotations=q,
        skeleton=params.skeleton(),
        root=root,
        fps=fps,
        source=f"synth:{params.style}:{condition}:{subject}:seed{seed}",
        exact=True,
        rig="mocapdb",
    )
    labels = _labels(motion, theta, params, condition, kick_cycles)
    return SynthClip(motion, labels, params, condition, subject, seed)


def _trunk(params: SwimParams, condition: str, theta: Array, amp: Array) -> tuple[Array, Array]:
    """The base orientation (prone or supine) and the trunk with roll and pitch, (n, 4)."""
    n = theta.size
    style = params.style
    roll_scale = {"underwater": 1.0, "lying": params.lying_roll, "hanging": 0.3, "standing": 1.0}[condition]
    # the body lies on the side of the gliding arm (the left shoulder lowest in the left
    # glide) and rolls back as that arm pulls, so the glide forearm is nearly still
    roll = -params.roll_deg * amp * roll_scale * np.cos(2 * np.pi * (theta - 0.05))
    if style == "breaststroke":
        pitch = 14.0 * amp * _bump(np.mod(theta, 1.0), np.array([0.62, -0.38, 1.62]), 0.2) - 3.0
    elif style == "butterfly":
        pitch = 9.0 * amp * np.sin(2 * np.pi * (2 * theta + 0.1))
    else:
        pitch = 2.0 * np.sin(4 * np.pi * theta)
    if condition in ("lying", "standing"):
        pitch = 0.1 * pitch
    base = quat_identity((n,)) if style != "backstroke" else np.tile(quat_exp(np.pi * _X), (n, 1))
    return base, quat_mul(base, quat_mul(_rot(_Z, pitch), _rot(_X, roll)))


def _head(params: SwimParams, theta: Array, trunk: Array) -> Array:
    """The head (n, 4): breathing turns (crawl), lifts (breaststroke, butterfly), tucked
    chin (backstroke)."""
    n = theta.size
    style = params.style
    head_turn = np.zeros(n)
    head_lift = np.zeros(n)
    if style == "crawl" and params.breath_every:
        strokes = np.arange(0, 2 * (theta.max() + 2), params.breath_every)
        side = np.where(strokes % 2 == 0, 1.0, -1.0)  # even strokes: left arm, turn left
        centres = strokes / 2 + 0.6  # as the breathing-side arm ends its push
        for s in (1.0, -1.0):
            head_turn += s * 50.0 * _bump(theta, centres[side == s], 0.3)
    elif style in ("breaststroke", "butterfly"):
        head_lift = 20.0 * _bump(np.mod(theta, 1.0), np.array([0.6, -0.4, 1.6]), 0.2)
    elif style == "backstroke":
        head_lift = np.full(n, -15.0)  # chin slightly tucked, looking up
    return quat_mul(trunk, quat_mul(_rot(_X, head_turn), _rot(_Z, head_lift)))


def _arms(q: Array, params: SwimParams, condition: str, theta: Array, amp: Array, trunk: Array) -> None:
    """Upper arms, forearms and hands into ``q`` (n, 14, 4)."""
    n = theta.size
    style = params.style
    wrap, keys = ARM_KEYS[style]
    for side, sign in (("l", -1.0), ("r", 1.0)):
        u = theta + (0.5 if (STROKES[style].alternating and side == "r") else 0.0)
        if params.glide:  # dwell in the glide (key phase ~0.06), hurry through the rest
            u = u - params.glide / (2 * np.pi) * np.sin(2 * np.pi * (u - GLIDE_PHASE))
        asym = 1.0 + (params.asymmetry if side == "l" else -params.asymmetry)
        mime = 1.0
        if condition != "underwater":
            # a stroke mimed on land is not the stroke in the water (seed, Fig. 10): with no
            # water to hold, the pull comes early and fast and the elbow bends less
            u = u + MIME_PHASE_SHIFT * (np.sin(2 * np.pi * (u - 0.25)) + 1.0) / (2 * np.pi)
            mime = MIME_ELBOW
        sweep = _periodic(u, keys, 1, wrap)
        tilt = _periodic(u, keys, 2)
        twist = _periodic(u, keys, 3) * asym * mime
        elbow = np.clip(
            _periodic(u, keys, 4) * (params.elbow_bend_deg / 95.0) * amp * asym * mime, 0.0, 150.0
        )
        wrist = _periodic(u, keys, 5) * amp * mime
        if condition == "lying":  # the table stops the arm going below the body
            # strongest with the arm across the body's long axis, nil along it (where a
            # tilt would only spin the arm about itself), and only on the pulling side; the
            # bent forearm counts too (elbow flexion turns it towards the front, −ψ)
            way = 1.0 if wrap > 0 else -1.0
            upper_side = np.clip(way * np.sin(np.radians(sweep)), 0.0, 1.0)
            fore_side = np.clip(way * np.sin(np.radians(sweep - elbow)), 0.0, 1.0)
            table = np.maximum(upper_side, fore_side) ** 2
            tilt = tilt + table * np.maximum(78.0 - tilt, 0.0)
            elbow = elbow * (1.0 - 0.4 * table)
            twist = twist * (1.0 - table)  # no high-elbow internal rotation against a table
        # the sweep plane holds the long axis (+X) and is tilted outwards about it
        forward = quat_between(np.array([0.0, 0.0, sign]), _X)  # T-pose arm → forward
        plane = quat_mul(_rot(_X, -sign * tilt), _rot(_Z, sweep))
        upper_local = quat_mul(plane, quat_mul(np.broadcast_to(forward, (n, 4)), _rot(_Z, twist)))
        upper = quat_mul(trunk, upper_local)
        fore = quat_mul(upper, _rot(_X, sign * elbow))
        hand = quat_mul(fore, _rot(_X, sign * wrist))
        q[:, BONE_INDEX[f"{side}_upper_arm"]] = upper
        q[:, BONE_INDEX[f"{side}_forearm"]] = fore
        q[:, BONE_INDEX[f"{side}_hand"]] = hand


def _legs(
    q: Array,
    params: SwimParams,
    condition: str,
    theta: Array,
    amp: Array,
    base: Array,
    trunk: Array,
    kick_cycles: float,
) -> None:
    """Thighs, calves and feet into ``q`` (n, 14, 4), as hinge angles: positive lifts the
    feet towards the back."""
    n = theta.size
    style = params.style
    for side, lat in (("l", -1.0), ("r", 1.0)):
        if condition == "standing":
            hip = knee = abduct = np.zeros(n)
            foot = np.zeros(n)
        elif style == "breaststroke":
            u = np.mod(theta, 1.0)
            hip = _periodic(u, WHIP_KEYS, 1) * amp
            knee = np.clip(_periodic(u, WHIP_KEYS, 2) * amp, 0, 150)
            foot = _periodic(u, WHIP_KEYS, 3)
            abduct = _periodic(u, WHIP_KEYS, 4)
        else:
            together = style == "butterfly"
            xi = kick_cycles * theta + (0.0 if together or side == "l" else 0.5) + 0.1
            kamp = (
                params.kick_amp_deg
                * amp
                * (1.0 + (params.asymmetry if side == "l" else -params.asymmetry) / 2)
            )
            hip = kamp * np.sin(2 * np.pi * xi) - 4.0
            knee = params.knee_bend_deg * amp * 0.5 * (1 + np.cos(2 * np.pi * (xi - 0.3)))
            foot = 75.0 + 10.0 * np.sin(2 * np.pi * (xi - 0.4))
            abduct = np.zeros(n)
        frame = base if condition == "standing" else trunk
        thigh = quat_mul(frame, quat_mul(_rot(_Y, -lat * abduct), _rot(HINGE_AXIS, hip)))
        calf = quat_mul(thigh, _rot(HINGE_AXIS, knee))
        q[:, BONE_INDEX[f"{side}_thigh"]] = thigh
        q[:, BONE_INDEX[f"{side}_calf"]] = calf
        q[:, BONE_INDEX[f"{side}_foot"]] = quat_mul(calf, _rot(HINGE_AXIS, foot))


def _world(
    params: SwimParams,
    condition: str,
    theta: Array,
    amp: Array,
    fps: float,
    heading_deg: float | None,
    rng: np.random.Generator,
) -> tuple[Array, Array]:
    """The capture's world rotation (n, 4) and the root (n, 3) before it: moving forward
    underwater, on a table, in a harness or standing."""
    n = theta.size
    root = np.zeros((n, 3))
    if condition == "underwater":
        surge = {"breaststroke": 0.35, "butterfly": 0.25}.get(params.style, 0.1)
        velocity = params.speed * (1 + surge * np.sin(2 * np.pi * 2 * theta))
        root[:, 0] = np.concatenate([[0.0], np.cumsum(0.5 * (velocity[1:] + velocity[:-1]) / fps)])
        root[:, 1] = 0.02 * np.sin(2 * np.pi * 2 * theta)
        return quat_identity((n,)), root
    heading = rng.uniform(-180, 180) if heading_deg is None else heading_deg
    world = np.tile(quat_exp(np.radians(heading) * _Y), (n, 1))
    if condition == "standing":
        world = quat_mul(world, quat_exp(np.pi / 2 * _Z))  # head up: +X → +Y
        root[:, 1] = 1.0
    elif condition == "hanging":
        sway = 6.0 * amp * np.sin(2 * np.pi * (theta + 0.2))  # reaction to the arms
        world = quat_mul(world, _rot(_Y, sway))
        root[:, 1] = 1.2
    else:
        root[:, 1] = 0.9
    return world, root


def _kick_cycles(params: SwimParams) -> float:
    """Kick cycles of each leg per arm cycle."""
    if params.style == "breaststroke":
        return 1.0
    if params.style == "butterfly":
        return max(params.kick_beats / 2, 1.0)
    return params.kick_beats / 2


def _labels(motion: Motion, theta: Array, params: SwimParams, condition: str, kick_cycles: float) -> Labels:
    """True boundaries from the noise-free kinematics (see the module doc)."""
    t = motion.t
    arms: dict[str, list[float]] = {}
    for side in ("l", "r"):
        u = theta + (0.5 if (STROKES[params.style].alternating and side == "r") else 0.0)
        speed = vec_norm(bone_angular_velocity(motion, f"{side}_forearm"))
        # "stretched out for a short while": the minimum of the speed averaged over 40 ms,
        # so a momentary notch at the end of the entry does not count as the glide
        speed = moving_average(speed, max(int(round(0.04 * motion.fps)), 1))
        times = []
        for k in range(int(np.floor(u.min())), int(np.ceil(u.max())) + 1):
            win = np.flatnonzero((u > k - 0.2) & (u < k + 0.25))
            # a glide is labelled only if its whole window lies inside the clip
            if win.size == 0 or win[0] == 0 or win[-1] == t.size - 1:
                continue
            times.append(float(t[win[np.argmin(speed[win])]]))
        arms[f"{side}_arm"] = times
    legs: dict[str, list[float]] = {}
    for side in ("l", "r"):
        if condition == "standing" or kick_cycles == 0:
            legs[f"{side}_leg"] = []
            continue
        w = bone_angular_velocity(motion, f"{side}_calf")
        # hinge axis in the calf frame: the trunk's hinge axis seen from the calf
        rel = quat_mul(quat_conj(motion.bone(f"{side}_calf")), motion.bone("trunk"))
        hinge = vec_dot(w, quat_apply(rel, HINGE_AXIS))
        period = 60.0 / (params.stroke_rate * kick_cycles)
        starts = kick_up_starts(
            hinge, 0.25 * np.percentile(np.abs(hinge), 90), int(0.5 * period * motion.fps)
        )
        # interpolate each zero crossing between frames; drop one at the very first frame
        starts = starts[starts > 0]
        h0, h1 = hinge[starts - 1], hinge[starts]
        frac = np.where(h1 != h0, -h0 / np.where(h1 != h0, h1 - h0, 1.0), 0.0)
        legs[f"{side}_leg"] = [float(x) for x in t[starts - 1] + frac / motion.fps]
    return Labels(arms, legs, params.stroke_rate, params.stroke_rate * kick_cycles)
