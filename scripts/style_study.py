"""Which stroke features, classifier and unsure threshold tell swimming styles apart on
swimmers the model never saw: the development bench behind
:data:`mocapdb.signals.style.STYLE_FEATURES` (the product's own figure is
``mocapdb study recorded``; this script is for choosing, fast).

Every arm stroke of every recording of the shared watch data (both Brunner folders, 18
swimmers) is cut once as ``mocapdb analyse`` cuts it and cached; then for each variant,
leave one swimmer out: a model fitted on the other swimmers' labelled strokes classifies
the held swimmer's strokes, each lap found in the signal takes its strokes' vote, and each
labelled lap is scored by the found lap covering most of it (as the study scores).

Choosing honestly: ``--choose-on`` names the swimmers a choice may look at (default the
five of ``swim-imu-brunner2019``); the table then gives the figure on the other thirteen
beside it, which nothing was chosen on.

Run: ``python scripts/style_study.py [--variants a,b] [--cache /tmp/style-cache.npz]``.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from mocapdb.analysis.analyse import label_laps, score_laps
from mocapdb.analysis.studies import swimmer_folders
from mocapdb.core.body import PARTS, parts_of_kind
from mocapdb.ingestion.recorded import MIN_SHARE, sample_strokes
from mocapdb.io.recording_files import read_recording
from mocapdb.signals.laps import detect_laps
from mocapdb.signals.parts import segment_parts
from mocapdb.signals.style import canonical_frame

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"
FIRST = ("swimmer11", "swimmer2", "swimmer4", "swimmer6", "swimmer7")
#: the swimmers choices look at from here on: the first five and four of the thirteen more
#: (the first in name order); the other nine are scored only
CHOOSE = (*FIRST, "swimmer0", "swimmer14", "swimmer15", "swimmer19")


def cut_all(cache: Path) -> dict:
    """Every arm stroke of every recording: flat arrays (one row per stroke) and the
    recordings' found and labelled laps, cached in ``cache`` (npz, no pickle)."""
    if cache.is_file():
        with np.load(cache, allow_pickle=False) as z:
            return {k: z[k] for k in z.files}
    rows: dict[str, list] = {
        k: [] for k in ("gyro", "acc", "offsets", "duration", "t0", "style", "swimmer", "rec")
    }
    laps_found, laps_true = [], []
    offset = 0
    for r, (swimmer, files) in enumerate_files():
        rec = read_recording(files, format="brunner2019", wrist="left")
        labels = sample_strokes(rec, files)
        found, _, _ = detect_laps(rec)
        laps_found += [(r, a, b) for a, b in found]
        laps_true += [(r, a, b, s) for a, b, s in label_laps(rec)]
        for name, cut in segment_parts(rec, parts_of_kind("arm")).items():
            sensor = PARTS[name].sensor
            cg, ca = canonical_frame(name)
            g, a = rec.bone_gyro(sensor) @ cg.T, rec.bone_acc(sensor) @ ca.T
            for s in cut.segments:
                names, counts = np.unique(labels[s.start : s.stop], return_counts=True)
                best = int(np.argmax(counts))
                label = str(names[best]) if names[best] and counts[best] >= MIN_SHARE * counts.sum() else ""
                rows["gyro"].append(g[s.start : s.stop])
                rows["acc"].append(a[s.start : s.stop])
                rows["offsets"].append(offset)
                offset += s.stop - s.start
                rows["duration"].append(s.duration)
                rows["t0"].append(s.t0 - rec.t[0])
                rows["style"].append(label)
                rows["swimmer"].append(swimmer)
                rows["rec"].append(r)
    out = {
        "gyro": np.concatenate(rows["gyro"]),
        "acc": np.concatenate(rows["acc"]),
        "offsets": np.asarray([*rows["offsets"], offset]),
        "duration": np.asarray(rows["duration"]),
        "t0": np.asarray(rows["t0"]),
        "style": np.asarray(rows["style"], dtype=str),
        "swimmer": np.asarray(rows["swimmer"], dtype=str),
        "rec": np.asarray(rows["rec"]),
        "laps_found": np.asarray(laps_found, dtype=np.float64).reshape(-1, 3),
        "laps_true": np.asarray([(r, a, b) for r, a, b, _ in laps_true], dtype=np.float64).reshape(-1, 3),
        "laps_true_style": np.asarray([s for *_, s in laps_true], dtype=str),
        "rec_swimmer": np.asarray([s for _, (s, _) in enumerate_files()], dtype=str),
    }
    np.savez(cache, **out)
    return out


def enumerate_files():
    swimmers = swimmer_folders([DATA / "swim-imu-brunner2019", DATA / "swim-imu-brunner2019-more"])
    pairs = [(s, f) for s, fs in swimmers.items() for f in fs]
    return enumerate(pairs)


def strokes_of(d: dict) -> tuple[list, list]:
    o = d["offsets"]
    return [d["gyro"][o[i] : o[i + 1]] for i in range(len(o) - 1)], [
        d["acc"][o[i] : o[i + 1]] for i in range(len(o) - 1)
    ]


def loso(
    d: dict,
    x: np.ndarray,
    fit: Callable,
    held_out: list[str],
    train_on: Callable[[str], list[str]] | None = None,
    one_model: bool = False,
) -> list[tuple]:
    """Leave each of ``held_out`` out: per labelled lap (swimmer, truth, found, probability
    of the found style: the mean over the lap's strokes)."""
    out = []
    labelled = d["style"] != ""
    model = None
    for held in held_out:
        pool = [s for s in np.unique(d["swimmer"]) if s != held] if train_on is None else train_on(held)
        train = labelled & np.isin(d["swimmer"], pool)
        if model is None or not one_model:
            model = fit(x[train], d["style"][train])
        test = np.flatnonzero((d["swimmer"] == held) & ~d.get("aug", np.zeros(len(d["swimmer"]), dtype=bool)))
        p, classes = model.predict_proba(x[test]), model.classes_
        recs, t0, dur = d["rec"][test], d["t0"][test], d["duration"][test]
        for r in np.unique(recs):
            found = []
            for _, a, b in d["laps_found"][d["laps_found"][:, 0] == r]:
                inside = (recs == r) & (t0 >= a) & (t0 + dur <= b + 1e-9)
                if inside.any():
                    votes = np.bincount(p[inside].argmax(1), minlength=len(classes))
                    k = int(np.argmax(votes))
                    found.append(
                        {"t0": a, "t1": b, "style": str(classes[k]), "p": float(p[inside, k].mean())}
                    )
                else:
                    found.append({"t0": a, "t1": b, "style": None, "p": 0.0})
            keep = d["laps_true"][:, 0] == r
            truth = [
                (a, b, s)
                for (_, a, b), s in zip(d["laps_true"][keep], d["laps_true_style"][keep], strict=True)
            ]
            for (a, b, s), (_, f) in zip(truth, score_laps(found, truth), strict=True):
                over = [max(0.0, min(b, lap["t1"]) - max(a, lap["t0"])) for lap in found]
                pr = found[int(np.argmax(over))]["p"] if f is not None else 0.0
                out.append((held, s, f, pr))
    return out


def summary(pairs: list, swimmers: set[str] | None = None) -> str:
    rows = [p for p in pairs if swimmers is None or p[0] in swimmers]
    if not rows:
        return "-"
    right = np.mean([t == f for _, t, f, _ in rows])
    styles = sorted({t for _, t, _, _ in rows})
    rec = {s: np.mean([f == s for _, t, f, _ in rows if t == s]) for s in styles}
    return f"{right:6.1%} of {len(rows):3d} laps  min recall {min(rec.values()):.2f} " + " ".join(
        f"{s[:5]} {v:.2f}" for s, v in rec.items()
    )


def hgb(x, y):
    from mocapdb.library.style import _classifier

    return _classifier(len(x)).fit(x, y)


def features_base(d: dict) -> np.ndarray:
    from mocapdb.signals.style import strokes_features

    g, a = strokes_of(d)
    return strokes_features(g, a, d["duration"])


def _roll(v: np.ndarray, theta) -> np.ndarray:
    """Vectors (m, 3) turned by -theta about Z (the forearm's axis in the bone frame)."""
    c, s = np.cos(theta), np.sin(theta)
    out = v.copy()
    out[..., 0] = c * v[..., 0] + s * v[..., 1]
    out[..., 1] = -s * v[..., 0] + c * v[..., 1]
    return out


def features_rolled(d: dict, by: str) -> np.ndarray:
    """The base features with each stroke's x-y plane turned so that the mean
    accelerometer (mostly gravity) of its recording (or of the stroke) lies along +x."""
    from mocapdb.signals.style import strokes_features

    g, a = strokes_of(d)
    if by == "rec":
        theta = {}
        for r in np.unique(d["rec"]):
            m = np.concatenate([a[i] for i in np.flatnonzero(d["rec"] == r)]).mean(0)
            theta[r] = np.arctan2(m[1], m[0])
        th = [theta[r] for r in d["rec"]]
    elif by == "sample":
        th = [np.arctan2(x[:, 1], x[:, 0]) for x in a]
    else:
        th = [np.arctan2(x[:, 1].mean(), x[:, 0].mean()) for x in a]
    return strokes_features(
        [_roll(x, t) for x, t in zip(g, th, strict=True)],
        [_roll(x, t) for x, t in zip(a, th, strict=True)],
        d["duration"],
    )


def features_tempo(d: dict, x: np.ndarray | None = None) -> np.ndarray:
    """The base features with the duration divided by its recording's median."""
    x = (features_base(d) if x is None else x).copy()
    for r in np.unique(d["rec"]):
        m = d["rec"] == r
        x[m, 0] = d["duration"][m] / np.median(d["duration"][m])
    return x


def augmented(d: dict, degrees=(-30.0, 30.0)) -> dict:
    """``d`` with each stroke also turned about the forearm by each of ``degrees``
    (training rows only: the held swimmer is scored on its strokes as worn)."""
    g, a = strokes_of(d)
    out_g, out_a, keys = list(g), list(a), ["duration", "t0", "style", "swimmer", "rec"]
    extra = {k: [d[k]] for k in keys}
    aug = [np.zeros(len(g), dtype=bool)]
    for deg in degrees:
        th = np.radians(deg)
        out_g += [_roll(x, th) for x in g]
        out_a += [_roll(x, th) for x in a]
        for k in keys:
            extra[k].append(d[k])
        aug.append(np.ones(len(g), dtype=bool))
    lengths = np.array([len(x) for x in out_g])
    e = dict(d)
    e.update({k: np.concatenate(v) for k, v in extra.items()})
    e["gyro"], e["acc"] = np.concatenate(out_g), np.concatenate(out_a)
    e["offsets"] = np.concatenate([[0], np.cumsum(lengths)])
    e["aug"] = np.concatenate(aug)
    return e


def feature_groups(with_acc: bool = True) -> dict[str, np.ndarray]:
    """Column indices of :func:`~mocapdb.signals.style.strokes_features` by what they
    describe (its layout: the duration; per signal block its means, standard deviations,
    percentiles and spectrum; the correlations)."""
    from mocapdb.signals.style import STYLE_FEATURES

    spec = STYLE_FEATURES["spectrum"]
    bins = spec["bins"][1] - spec["bins"][0] + 1
    blocks = (
        {"gyro xyz": 3, "gyro norm": 1, "acc xyz": 3, "acc norm": 1}
        if with_acc
        else {"gyro xyz": 3, "gyro norm": 1}
    )
    groups: dict[str, list[int]] = {"duration": [0]}
    col = 1
    for name, w in blocks.items():
        for what, n in (("mean", w), ("std", w), ("percentiles", 3 * w), ("spectrum", bins * w)):
            groups.setdefault(f"{name} {what}", []).extend(range(col, col + n))
            groups.setdefault(what, []).extend(range(col, col + n))
            groups.setdefault(name.split()[0], []).extend(range(col, col + n))
            col += n
    if with_acc:
        groups["correlations"] = list(range(col, col + 15))
        col += 15
    return {k: np.asarray(v) for k, v in groups.items()}


FEATURES: dict[str, Callable] = {
    "base": features_base,
    "roll_rec": lambda d: features_rolled(d, "rec"),
    "roll_stroke": lambda d: features_rolled(d, "stroke"),
    "tempo": features_tempo,
    "roll_sample": lambda d: features_rolled(d, "sample"),
    "roll_stroke_tempo": lambda d: features_tempo(d, features_rolled(d, "stroke")),
}


def hgb_reg(x, y):
    from sklearn.ensemble import HistGradientBoostingClassifier

    return HistGradientBoostingClassifier(
        max_leaf_nodes=8, l2_regularization=1.0, min_samples_leaf=20, random_state=0
    ).fit(x, y)


def logreg(x, y):
    from sklearn.linear_model import LogisticRegression
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    return make_pipeline(StandardScaler(), LogisticRegression(C=0.1, max_iter=2000)).fit(x, y)


def logreg_c(c: float) -> Callable:
    def fit(x, y):
        from sklearn.linear_model import LogisticRegression
        from sklearn.pipeline import make_pipeline
        from sklearn.preprocessing import StandardScaler

        return make_pipeline(StandardScaler(), LogisticRegression(C=c, max_iter=3000)).fit(x, y)

    return fit


class _Mean:
    """The mean of fitted models' probabilities (their classes must agree)."""

    def __init__(self, models):
        self.models = models
        self.classes_ = models[0].classes_
        assert all((m.classes_ == self.classes_).all() for m in models)

    def predict_proba(self, x):
        return np.mean([m.predict_proba(x) for m in self.models], axis=0)


def ensemble(x, y):
    return _Mean([hgb(x, y), logreg(x, y)])


FITS: dict[str, Callable] = {
    "hgb": hgb,
    "hgb_reg": hgb_reg,
    "logreg": logreg,
    "lr003": logreg_c(0.03),
    "lr01": logreg_c(0.01),
    "lr03": logreg_c(0.3),
    "lr1": logreg_c(1.0),
    "ens": ensemble,
}


def calibrated(d: dict, x: np.ndarray, fit: Callable, names: list[str], groups: int = 4) -> list[tuple]:
    """Leave each swimmer out, the lap probabilities calibrated inside the fold as the
    product calibrates them (:class:`~mocapdb.library.style.LapCalibration`: the other
    swimmers in ``groups`` groups give out-of-fold laps). (swimmer, truth, found, raw,
    calibrated)."""
    from mocapdb.library.style import LapCalibration

    out = []
    for held in names:
        pool = [s for s in names if s != held]
        inner = []
        for f in (pool[i::groups] for i in range(groups)):
            inner += loso_one(d, x, fit, f, [s for s in pool if s not in f])
        cal = LapCalibration.fit(np.array([p for *_, p in inner]), np.array([t == f for _, t, f, _ in inner]))
        out += [(h, t, f, p, float(cal(p))) for h, t, f, p in loso_one(d, x, fit, [held], pool)]
    return out


def loso_one(d, x, fit, held: list[str], train: list[str]) -> list[tuple]:
    """Laps of the swimmers ``held`` scored against one model of ``train``."""
    return loso(d, x, fit, held, lambda h: train, one_model=True)


def reliability(rows: list[tuple]) -> str:
    """Accuracy per band of calibrated probability, and answered share and accuracy at
    thresholds."""
    q = np.array([r[4] for r in rows])
    ok = np.array([r[1] == r[2] for r in rows])
    lines = []
    for lo, hi in ((0, 0.5), (0.5, 0.8), (0.8, 0.9), (0.9, 0.95), (0.95, 1.01)):
        m = (q >= lo) & (q < hi)
        if m.any():
            right, mean = ok[m].mean(), q[m].mean()
            lines.append(
                f"    p in [{lo:.2f}, {hi:.2f}): {m.sum():3d} laps, {right:6.1%} right, mean p {mean:.3f}"
            )
    for th in (0.5, 0.7, 0.8, 0.9, 0.95):
        m = q >= th
        right = ok[m].mean() if m.any() else float("nan")
        lines.append(f"    unsure below {th:.2f}: answered {m.mean():6.1%}, right {right:6.1%}")
    return "\n".join(lines)


def unlike_held_out(d: dict, x: np.ndarray, names: list[str]) -> str:
    """Leave each swimmer out: the novelty model of the others (their swimmers in the
    style model's groups), and how many of the held-out swimmer's laps it calls unlike."""
    from mocapdb.library.lap_calibration import lap_ids
    from mocapdb.library.novelty import Novelty, lap_medians
    from mocapdb.library.style import CALIBRATION_GROUPS

    sw = d["swimmer"]
    laps = lap_ids(d["rec"].astype(str), np.zeros(len(sw), dtype=str), d["style"], d["t0"], d["duration"])
    lines, flagged, total = [], 0, 0
    for held in names:
        train = sw != held
        group = {s: i % CALIBRATION_GROUPS for i, s in enumerate(sorted(set(sw[train])))}
        model = Novelty.fit(x[train], np.array([group[s] for s in sw[train]]), laps[train])
        held_laps = laps[~train]
        sizes = np.unique(held_laps, return_counts=True)[1]
        medians = lap_medians(model.distances(x[~train]), held_laps)
        n = sum(bool(model.unlike(model.typicality(m, k), k)) for m, k in zip(medians, sizes, strict=True))
        lines.append(f"   {held}: {n} of {len(sizes)} laps unlike")
        flagged, total = flagged + n, total + len(sizes)
    return "\n".join([*lines, f"   all: {flagged} of {total} held-out laps unlike ({flagged / total:.1%})"])


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--cache", default="/tmp/style-cache.npz")
    ap.add_argument("--features", default="base")
    ap.add_argument("--fit", default="hgb")
    ap.add_argument("--full", action="store_true", help="also leave each of the 18 out")
    ap.add_argument("--ablate", default="", help="drop these feature groups, one at a time")
    ap.add_argument(
        "--augment", default="", help="train on strokes also turned by these degrees, e.g. -30,30"
    )
    ap.add_argument(
        "--calibrate", action="store_true", help="leave each of the 18 out, calibrated in the fold"
    )
    ap.add_argument(
        "--novelty", action="store_true", help="leave each of the 18 out: held-out laps called unlike"
    )
    args = ap.parse_args()
    t = time.perf_counter()
    d = cut_all(Path(args.cache))
    if args.augment:
        d = augmented(d, [float(v) for v in args.augment.split(",")])
    names = sorted(set(d["swimmer"].tolist()))
    others = [n for n in names if n not in CHOOSE]
    labelled = int((d["style"] != "").sum())
    print(f"{len(d['duration'])} strokes, {labelled} labelled, in {time.perf_counter() - t:.1f} s")
    if args.novelty:
        print(unlike_held_out(d, features_base(d), names))
        raise SystemExit(0)
    if args.ablate:
        x0 = features_base(d)
        groups = feature_groups()
        assert max(v.max() for v in groups.values()) == x0.shape[1] - 1
        for g in args.ablate.split(","):
            keep = np.setdiff1d(np.arange(x0.shape[1]), groups[g])
            t = time.perf_counter()
            inner = loso(
                d, x0[:, keep], FITS[args.fit], list(CHOOSE), lambda h: [f for f in CHOOSE if f != h]
            )
            five = loso(d, x0[:, keep], FITS[args.fit], others, lambda h: list(CHOOSE), one_model=True)
            print(f"without {g:<14} ({time.perf_counter() - t:4.0f} s)", flush=True)
            print(f"   LOSO within the 9 (choose on): {summary(inner)}")
            print(f"   library of the 9, the other 9: {summary(five)}")
        raise SystemExit(0)
    for fname in args.features.split(","):
        x = FEATURES[fname](d)
        if args.calibrate:
            t = time.perf_counter()
            rows = calibrated(d, x, FITS[args.fit], names)
            print(f"{fname} {args.fit}, calibrated in each fold ({time.perf_counter() - t:.0f} s)")
            print(f"   all 18: {summary([r[:4] for r in rows])}")
            print(reliability(rows))
            continue
        for kname in args.fit.split(","):
            t = time.perf_counter()
            if args.full:
                pairs = loso(d, x, FITS[kname], names)
            inner = loso(d, x, FITS[kname], list(CHOOSE), lambda h: [f for f in CHOOSE if f != h])
            five = loso(d, x, FITS[kname], others, lambda h: list(CHOOSE), one_model=True)
            print(f"{fname:>12} {kname:>6} ({time.perf_counter() - t:4.0f} s)", flush=True)
            print(f"   LOSO within the 9 (choose on): {summary(inner)}")
            print(f"   library of the 9, the other 9: {summary(five)}")
            if args.full:
                print(f"   LOSO 18, the 9 chosen on: {summary(pairs, set(CHOOSE))}")
                print(f"   LOSO 18, the other 9:     {summary(pairs, set(others))}")
