"""The style of arm strokes, learnt from a library's labelled recordings: the one style
model (:class:`StyleModel`), and where a library keeps it.

The model is gradient-boosted trees (scikit-learn) on
:func:`~mocapdb.signals.style.strokes_features` of a library's arm segments of one
condition (by default its sensor-only clips, condition :data:`~mocapdb.core.body.RECORDED`:
labelled recordings, :mod:`mocapdb.ingestion.recorded`), each stroke read as a left wrist
reads it. A second classifier per turn of the axes tells whether a recording's strokes look
like the other wrist's (a watch worn on the other side than its column map says).

**Stored once per library version.** Ingesting labelled recordings fits the model of the
new version (:func:`store_style_model`; ``mocapdb index`` refits a missing or damaged one)
and keeps it in ``LIB/indexes/style-<digest>.npz``: the trees' own arrays
(:class:`~.trees.TreeEnsemble`, read with ``allow_pickle=False``), never pickle, loaded in
milliseconds without scikit-learn. ``LIB/indexes/style.json`` lists
each file with its sha256, the scikit-learn version and feature spec it was fitted with, and
which versions use it (versions with the same labelled strokes share one file). Loading
(:func:`load_style_model`) checks the checksum first: a damaged file is refused, never used.
"""

from __future__ import annotations

import hashlib
import io
import json
import time
import zipfile
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

import numpy as np
import pyarrow as pa
from numpy.typing import NDArray

from ..core.atomic import atomic_write, atomic_write_text
from ..core.body import PARTS, RECORDED, parts_of_kind
from ..core.cores import capped_threads
from ..core.errors import InputError, LibraryError
from ..io.columns import FORMATS
from ..io.recording_files import other_wrist_maps
from ..signals.style import canonical_frame, other_wrist_turn, spec_hash, strokes_features, turn_signals
from .lap_calibration import (
    CALIBRATION_GROUPS,
    LAP_GAP_S,
    UNSURE_TARGET,
    LapCalibration,
    lap_ids,
    unsure_threshold,
    vote_laps,
)
from .manifest import member
from .novelty import Novelty
from .store import Store
from .trees import TreeEnsemble
from .wrist_check import fit_wrist_check, stored_threshold

if TYPE_CHECKING:
    from sklearn.ensemble import HistGradientBoostingClassifier

__all__ = [
    "CALIBRATION_GROUPS",
    "LAP_GAP_S",
    "UNSURE_TARGET",
    "LapCalibration",
    "StyleModel",
    "lap_ids",
    "load_style_model",
    "store_style_model",
    "style_entry",
    "style_manifest",
    "turn_key",
    "unsure_threshold",
    "verify_style",
    "vote_laps",
]

Array = NDArray[np.float64]


class LibraryView(Protocol):
    """What a model is fitted from: a library's store, version and excluded ids
    (:class:`mocapdb.query.Library` is one)."""

    store: Store
    version: int
    exclude: frozenset[str] | set[str]


def _classifier(n: int) -> HistGradientBoostingClassifier:
    """Gradient-boosted trees for ``n`` training strokes: sklearn's defaults, but leaves of
    fewer strokes in a small library (the default 20 would allow no split below 40)."""
    # imported here: scikit-learn's import (~0.9 s) is paid only by the commands that classify
    from sklearn.ensemble import HistGradientBoostingClassifier

    return HistGradientBoostingClassifier(min_samples_leaf=int(np.clip(n // 10, 1, 20)), random_state=0)


def turn_key(gyro_turn: Array, acc_turn: Array) -> str:
    """16 hex digits naming a pair of turns (3×3) of the axes, as the side classifiers are
    kept (rounded to 1e-9, so the same turn computed twice names the same classifier)."""
    # + 0.0: -0.0 and 0.0 must give the same bytes
    a = np.round(np.asarray(gyro_turn, dtype=np.float64), 9) + 0.0
    b = np.round(np.asarray(acc_turn, dtype=np.float64), 9) + 0.0
    return hashlib.sha256(a.tobytes() + b.tobytes()).hexdigest()[:16]


@dataclass(frozen=True)
class _Training:
    """A model's training strokes, as a left wrist's bone frame reads them."""

    gyro: list[Array]  #: rad/s
    acc: list[Array | None]  #: m/s² (None: not stored)
    durations: Array  #: s
    features: Array  #: :func:`~mocapdb.signals.style.strokes_features` of each
    styles: np.ndarray
    subjects: tuple[str, ...]
    #: per stroke: its swimmer, and the lap it belongs to (:func:`lap_ids`)
    stroke_subjects: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=str))
    laps: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=np.int64))


@dataclass(frozen=True, eq=False)
class StyleModel:
    """The style of arm strokes, learnt from a library's sensor-only segments (each read as
    a left wrist reads it), and a check of which wrist a recording's watch is on."""

    classifier: TreeEnsemble  #: the style of a stroke (trees fitted by scikit-learn)
    segments: int
    subjects: tuple[str, ...]
    uses_acc: bool  #: the library holds every stroke's accelerometer (format 2)
    #: the other-wrist classifier of each turn (:func:`turn_key`), fitted or stored
    sides: dict[str, TreeEnsemble] = field(default_factory=dict, repr=False)
    #: the training strokes, read when a side classifier not stored is wanted
    training: Callable[[], _Training] | None = field(default=None, repr=False)
    source: str = "fitted"  #: "fitted" now, or "stored" (read from the library)
    #: P(a lap's voted style is right) from its raw probability
    calibration: LapCalibration = field(default_factory=LapCalibration)
    #: how unlike the training strokes a lap is (None: too few swimmers to measure)
    novelty: Novelty | None = field(default=None, repr=False)
    #: per turn of :attr:`sides` (every one has its threshold), the share of strokes above
    #: which a recording is read as the other wrist's (:func:`~.wrist_check.choose_wrist_threshold`)
    wrist_thresholds: dict[str, float] = field(default_factory=dict)

    @classmethod
    def fit(cls, lib: LibraryView, condition: str = RECORDED, calibrate: bool = True) -> StyleModel:
        """From every arm segment of ``lib``'s clips of ``condition`` (default its
        sensor-only clips; less ``lib.exclude``). Clips of motion capture hold their
        simulated gyro and no accelerometer: the model then reads the gyro alone. Without
        ``calibrate`` the lap probabilities stay raw (a study that answers every lap skips
        the calibration's :data:`CALIBRATION_GROUPS` extra fits)."""
        data = _read_training(lib.store, lib.version, condition, frozenset(lib.exclude))
        with capped_threads():
            classifier = TreeEnsemble.from_sklearn(
                _classifier(len(data.features)).fit(data.features, data.styles)
            )
            calibration = _calibrate(data) if calibrate else LapCalibration()
        novelty = Novelty.fit(data.features, _groups(data), data.laps) if calibrate else None
        uses_acc = bool(data.acc) and data.acc[0] is not None
        return cls(
            classifier,
            len(data.styles),
            data.subjects,
            uses_acc,
            {},
            lambda: data,
            calibration=calibration,
            novelty=novelty,
        )

    def predict(self, x: Array) -> list[str]:
        """The style of each row of :func:`~mocapdb.signals.style.strokes_features`."""
        return [str(s) for s in self.classifier.predict(np.atleast_2d(x))]

    def probabilities(self, x: Array) -> tuple[list[str], Array]:
        """The styles and each row's probability of each (rows, styles): the trees' softmax,
        not calibrated against outcomes."""
        return [str(c) for c in self.classifier.classes], self.classifier.probabilities(np.atleast_2d(x))

    def wrist_check(self, x: Array, gyro_turn: Array, acc_turn: Array) -> tuple[float, float]:
        """(the share of strokes, rows of :func:`~mocapdb.signals.style.strokes_features` as
        a left wrist reads them, that look like the library's strokes with their gyro and
        accelerometer vectors times ``gyro_turn`` and ``acc_turn`` (3×3): what a watch on
        the other wrist gives; the share above which they are read so, chosen on the
        library's swimmers). The check is learnt once per turn (stored with the model for
        the turns of the formats ingested)."""
        key = turn_key(gyro_turn, acc_turn)
        if key not in self.sides:
            self.sides[key], self.wrist_thresholds[key] = self._fit_side(gyro_turn, acc_turn)
        share = float(np.mean(self.sides[key].predict(np.atleast_2d(x))))
        return share, self.wrist_thresholds[key]

    def _fit_side(self, gyro_turn: Array, acc_turn: Array) -> tuple[TreeEnsemble, float]:
        if self.training is None:
            raise LibraryError("the style model holds no training strokes to learn a wrist check from")
        d = self.training()
        turned = strokes_features(turn_signals(d.gyro, gyro_turn), turn_signals(d.acc, acc_turn), d.durations)
        return fit_wrist_check(d.features, turned, _groups(d), d.laps, _classifier)


def _calibrate(data: _Training) -> LapCalibration:
    """The lap calibration of a model of ``data``: its swimmers in
    :data:`CALIBRATION_GROUPS` groups (by name, in turn), each group's laps voted by trees
    fitted on the other groups' strokes. Fewer than two swimmers: none (raw = calibrated)."""
    if len(data.subjects) < 2 or data.laps.size != len(data.styles):
        return LapCalibration()
    group = _groups(data)
    raw, right = [], []
    for g in np.unique(group):
        train, test = group != g, group == g
        if len(np.unique(data.styles[train])) < 2:
            continue  # trees of one style: every lap would be "right" at probability 1
        trees = TreeEnsemble.from_sklearn(
            _classifier(int(train.sum())).fit(data.features[train], data.styles[train])
        )
        ids, voted, r = vote_laps(trees.probabilities(data.features[test]), trees.classes, data.laps[test])
        truth = {lap: style for lap, style in zip(data.laps[test], data.styles[test], strict=True)}
        raw.append(r)
        right.append(voted == np.array([truth[i] for i in ids]))
    if not raw:
        return LapCalibration()
    return LapCalibration.fit(np.concatenate(raw), np.concatenate(right))


def _groups(data: _Training) -> np.ndarray:
    """Each training stroke's group: its swimmer's, the swimmers dealt in turn (by name)
    into :data:`CALIBRATION_GROUPS` groups (-1 for all when the laps are not known)."""
    if data.laps.size != len(data.styles):
        return np.full(len(data.styles), -1)
    groups = {s: i % CALIBRATION_GROUPS for i, s in enumerate(data.subjects)}
    return np.array([groups[s] for s in data.stroke_subjects], dtype=np.int64)


def _arm_segments(
    store: Store, version: int, condition: str, exclude: frozenset[str], columns: list[str]
) -> pa.Table:
    """``columns`` of the arm segments of ``condition`` in ``version``, less the segments
    and clips ``exclude`` names."""
    t = store.table(
        "segments",
        version,
        columns=list(dict.fromkeys(["segment_id", "clip_id", *columns])),
        where={"condition": condition, "part": list(parts_of_kind("arm"))},
    )
    if not exclude:
        return t
    ids = zip(t.column("segment_id").to_pylist(), t.column("clip_id").to_pylist(), strict=True)
    keep = [i for i, (s, c) in enumerate(ids) if s not in exclude and c not in exclude]
    return t.take(pa.array(keep, type=pa.int64()))


def _read_training(store: Store, version: int, condition: str, exclude: frozenset[str]) -> _Training:
    """The arm strokes of ``condition`` in ``version`` (less ``exclude``), their features
    and styles; an :class:`InputError` when there are none."""
    columns = ["subject", "stroke", "part", "duration", "t0", "gyro"]
    has_acc = store.format >= 2
    t = _arm_segments(store, version, condition, exclude, [*columns, "acc"] if has_acc else columns)
    if len(t) == 0:
        what = (
            "sensor-only clips to tell styles by: ingest labelled recordings "
            "(mocapdb ingest LIB REC... --format FORMAT)"
            if condition == RECORDED
            else f"arm segments from {condition} to tell styles by"
        )
        raise InputError(f"the library has no {what}", store.path)
    gyro = _per_row(t.column("gyro"))
    acc = _per_row(t.column("acc")) if has_acc else []
    uses_acc = bool(acc) and all(len(a) == len(g) and len(a) for a, g in zip(acc, gyro, strict=True))
    accs: list = acc if uses_acc else [None] * len(gyro)
    for i, part in enumerate(t.column("part").to_pylist()):
        cg, ca = canonical_frame(part)
        gyro[i], accs[i] = gyro[i] @ cg.T, None if accs[i] is None else accs[i] @ ca.T
    durations = t.column("duration").to_numpy()
    styles = np.asarray(t.column("stroke").to_pylist())
    subjects = np.asarray(t.column("subject").to_pylist())
    laps = lap_ids(
        np.asarray(t.column("clip_id").to_pylist()),
        np.asarray(t.column("part").to_pylist()),
        styles,
        t.column("t0").to_numpy(),
        durations,
    )
    return _Training(
        gyro,
        accs,
        durations,
        strokes_features(gyro, accs, durations),
        styles,
        tuple(sorted(set(subjects.tolist()))),
        subjects,
        laps,
    )


def _per_row(column: pa.ChunkedArray) -> list[Array]:
    """A list column of x, y, z samples as one (m, 3) array per row."""
    col = column.combine_chunks()
    offsets, flat = col.offsets.to_numpy(), np.asarray(col.values)
    return [flat[offsets[i] : offsets[i + 1]].reshape(-1, 3) for i in range(len(col))]


# ------------------------------------------------------------------------- storage


def _manifest_path(store: Store) -> Path:
    return store.path / "indexes" / "style.json"


def _sklearn_version() -> str:
    import sklearn

    return sklearn.__version__


def style_manifest(store: Store, strict: bool = False) -> dict:
    """``LIB/indexes/style.json``: ``{"entries": {name: entry}, "versions": {version:
    name}}``. A damaged listing reads as empty (the models are refitted), or with
    ``strict`` (verify) is a :class:`LibraryError`."""
    path = _manifest_path(store)
    empty: dict = {"entries": {}, "versions": {}}
    if not path.is_file():
        return empty
    try:
        data = json.loads(path.read_text())
        ok = (
            isinstance(data, dict)
            and isinstance(data.get("entries"), dict)
            and isinstance(data.get("versions"), dict)
            and all(isinstance(e, dict) and {"file", "sha256"} <= set(e) for e in data["entries"].values())
        )
        if not ok:
            raise ValueError("not a style model listing")
        for e in data["entries"].values():
            f = e["file"]
            if not isinstance(f, str) or f in ("", ".", "..") or "/" in f or "\\" in f or "\x00" in f:
                raise ValueError(f"it names {f!r}, which is not a file of indexes/")
    except (json.JSONDecodeError, UnicodeDecodeError, ValueError, LibraryError) as exc:
        if strict:
            raise LibraryError(f"indexes/style.json is corrupt ({exc})", store.path) from None
        return empty
    return data


def style_entry(store: Store, version: int) -> dict | None:
    """The stored style model's entry of ``version`` (None when it has none)."""
    m = style_manifest(store)
    name = m["versions"].get(str(version))
    return None if name is None else m["entries"].get(name)


def _digest(store: Store, version: int, condition: str) -> tuple[str, int]:
    """A name for the strokes a version's model learns from, and how many there are."""
    ids = np.sort(np.asarray(_arm_segments(store, version, condition, frozenset(), []).column("segment_id")))
    h = hashlib.sha256(f"{spec_hash()}|{condition}\n".encode())
    h.update("\n".join(ids.tolist()).encode())
    return h.hexdigest()[:12], int(ids.size)


def format_turns(store: Store, version: int) -> list[tuple[Array, Array]]:
    """The other-wrist turns (gyro, acc) of the built-in one-watch formats ``version``'s
    labelled recordings were read with (their clips' rig ``recording:<format>``), both
    wrists of each: the wrist checks an analysis of such recordings asks for."""
    rigs = store.table("clips", version, columns=["rig"], where={"condition": RECORDED}).column("rig")
    names = {r.removeprefix("recording:") for r in rigs.to_pylist() if r.startswith("recording:")}
    by_sensor = {p.sensor: name for name, p in PARTS.items() if p.kind == "arm"}
    return [
        other_wrist_turn(mount, axes, by_sensor[sensor])
        for n in sorted(names)
        if n in FORMATS
        for sensor, mount, axes in other_wrist_maps(FORMATS[n])
    ]


def store_style_model(
    store: Store, version: int, turns: Iterable[tuple[Array, Array]] = (), condition: str = RECORDED
) -> dict | None:
    """Fit ``version``'s style model and its other-wrist classifiers (of ``turns``, (gyro,
    acc) 3×3 pairs, of :func:`format_turns` and of the stored model of the same strokes),
    and store it with that version; None when the version holds no labelled arm strokes. A
    model already stored for the same strokes, intact and with those turns, is reused."""
    digest, n = _digest(store, version, condition)
    if n == 0:
        return None
    turns = [*turns, *format_turns(store, version)]
    name = f"style-{digest}"
    folder = store.path / "indexes"
    old = style_manifest(store)["entries"].get(name)
    wanted = {turn_key(g, a): [np.asarray(g).tolist(), np.asarray(a).tolist()] for g, a in turns}
    if old is not None:
        wanted = {**old.get("turns", {}), **wanted}
    if old is None or not _loadable(folder, old) or set(wanted) - set(old.get("turns", {})):
        t = time.perf_counter()
        model = StyleModel.fit(_View(store, version), condition)
        for key, (g, a) in wanted.items():
            model.sides[key], model.wrist_thresholds[key] = model._fit_side(np.array(g), np.array(a))
        data = _dumps(model)
        folder.mkdir(parents=True, exist_ok=True)
        atomic_write(folder / f"{name}.npz", lambda tmp: Path(tmp).write_bytes(data))
        old = {
            "file": f"{name}.npz",
            "sha256": hashlib.sha256(data).hexdigest(),
            "bytes": len(data),
            "sklearn": _sklearn_version(),
            "spec_hash": spec_hash(),
            "condition": condition,
            "segments": model.segments,
            "subjects": list(model.subjects),
            "uses_acc": model.uses_acc,
            "calibration": {
                "a": model.calibration.a,
                "b": model.calibration.b,
                "laps": model.calibration.laps,
                "wrong": model.calibration.wrong,
                "unsure": model.calibration.unsure,
            },
            "novelty_reference_strokes": 0 if model.novelty is None else int(model.novelty.reference.size),
            "turns": wanted,
            "wrist_thresholds": dict(sorted(model.wrist_thresholds.items())),
            "fit_s": round(time.perf_counter() - t, 3),
        }
    with store.lock():
        listing = style_manifest(store)
        listing["entries"][name] = old
        listing["versions"][str(version)] = name
        atomic_write_text(_manifest_path(store), json.dumps(listing, indent=1, sort_keys=True))
    return old


@dataclass(frozen=True)
class _View:
    store: Store
    version: int
    exclude: frozenset[str] = frozenset()


def _dumps(model: StyleModel) -> bytes:
    """The model's trees as one ``.npz`` (the style classifier's arrays ``style/...``, each
    wrist check's ``side/<turn key>/...``)."""
    arrays = model.classifier.to_arrays("style/")
    arrays["calibration"] = model.calibration.to_array()
    if model.novelty is not None:
        arrays.update(model.novelty.to_arrays("novelty/"))
    for key, side in model.sides.items():
        arrays.update(side.to_arrays(f"side/{key}/"))
        arrays[f"wrist_threshold/{key}"] = np.array(model.wrist_thresholds[key])
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


def _read_trees(
    data: bytes,
) -> tuple[TreeEnsemble, tuple[dict[str, TreeEnsemble], dict[str, float]], LapCalibration, Novelty | None]:
    """The style classifier, the wrist checks (trees and thresholds by turn), the lap
    calibration and the novelty model of a stored model's bytes; a :class:`ValueError` (or
    what ``np.load`` raises) when they do not make them."""
    with np.load(io.BytesIO(data), allow_pickle=False) as arrays:
        classifier = TreeEnsemble.from_arrays(arrays, "style/")
        keys = {k.split("/")[1] for k in arrays.files if k.startswith("side/")}
        sides = {k: TreeEnsemble.from_arrays(arrays, f"side/{k}/") for k in keys}
        thresholds = {k: stored_threshold(arrays, k) for k in keys}
        # a model stored before lap calibration has none: raw probabilities (its spec hash
        # differs, so analyses refit; verify must still find the file whole)
        calibration = (
            LapCalibration.from_array(arrays["calibration"]) if "calibration" in arrays.files else None
        )
        novelty = Novelty.from_arrays(arrays, "novelty/") if "novelty/center" in arrays.files else None
        return classifier, (sides, thresholds), calibration or LapCalibration(), novelty


#: What reading a damaged stored model raises.
_DAMAGE = (ValueError, KeyError, IndexError, OSError, EOFError, zipfile.BadZipFile)


def _loadable(folder: Path, entry: dict) -> bool:
    """Whether a stored model's file is intact (its checksum) and makes a model."""
    path = member(folder, entry["file"])
    try:
        data = path.read_bytes()
        if hashlib.sha256(data).hexdigest() != entry["sha256"]:
            return False
        _read_trees(data)
        return True
    except _DAMAGE:  # OSError among them: a missing file
        return False


def _intact(folder: Path, entry: dict) -> bool:
    path = member(folder, entry["file"])
    return path.is_file() and hashlib.sha256(path.read_bytes()).hexdigest() == entry["sha256"]


def load_style_model(store: Store, version: int) -> StyleModel | None:
    """``version``'s stored style model, its checksum checked; None when none is stored, or
    it was fitted on another feature spec (``mocapdb index`` refits it). A file that does
    not hold what was written is a :class:`LibraryError`."""
    listing = style_manifest(store, strict=True)  # a damaged listing is refused, not taken as none
    name = listing["versions"].get(str(version))
    entry = None if name is None else listing["entries"].get(name)
    if name is not None and entry is None:
        raise LibraryError(
            f"indexes/style.json lists style model {name} for version {version} but holds no such "
            f"entry: rebuild it with `mocapdb index {store.path}`",
            store.path,
        )
    if entry is None or entry.get("spec_hash") != spec_hash():
        return None
    path = member(store.path / "indexes", entry["file"])
    fix = f"rebuild it with `mocapdb index {store.path}`"
    try:
        data = path.read_bytes()
    except OSError:
        raise LibraryError(f"the style model of version {version} is missing ({path.name}): {fix}") from None
    if hashlib.sha256(data).hexdigest() != entry["sha256"]:
        raise LibraryError(
            f"the style model of version {version} ({path.name}) does not hold what was written "
            f"(checksum): {fix}",
            store.path,
        )
    try:
        classifier, (sides, thresholds), calibration, novelty = _read_trees(data)
    except _DAMAGE as exc:
        raise LibraryError(f"the style model of version {version} is unreadable ({exc}): {fix}") from None

    def training() -> _Training:
        return _read_training(store, version, entry.get("condition", RECORDED), frozenset())

    return StyleModel(
        classifier,
        int(entry["segments"]),
        tuple(entry["subjects"]),
        bool(entry["uses_acc"]),
        sides,
        training,
        "stored",
        calibration,
        novelty,
        thresholds,
    )


def verify_style(store: Store, versions: set[int]) -> list[str]:
    """Problems with the stored style models: a damaged listing, versions it names that the
    library does not have, files missing or changed since they were written."""
    try:
        listing = style_manifest(store, strict=True)
    except LibraryError as exc:
        return [exc.problem]
    problems = []
    for v, name in listing["versions"].items():
        if not v.isdigit() or int(v) not in versions:
            problems.append(f"a style model is listed for version {v}, which the library does not have")
        if name not in listing["entries"]:
            problems.append(f"version {v} lists style model {name}, which indexes/style.json does not hold")
    folder = store.path / "indexes"
    for name, e in listing["entries"].items():
        if not member(folder, e["file"]).is_file():
            problems.append(f"style model {name}: file missing")
        elif not _intact(folder, e):
            problems.append(f"style model {name}: its file changed since it was written (checksum)")
        elif not _loadable(folder, e):
            problems.append(f"style model {name}: its file does not make a model")
    return problems


def prune_style(store: Store, keep: set[int]) -> dict:
    """Delete the stored style models no version of ``keep`` uses (as
    :func:`~mocapdb.library.manifest.prune_indexes` does for indexes); what was removed."""
    folder = store.path / "indexes"
    with store.lock():
        listing = style_manifest(store, strict=True)
        versions = {v: n for v, n in listing["versions"].items() if v.isdigit() and int(v) in keep}
        used = set(versions.values())
        dropped = {n: e for n, e in listing["entries"].items() if n not in used}
        kept = {n: e for n, e in listing["entries"].items() if n in used}
        atomic_write_text(
            _manifest_path(store),
            json.dumps({"entries": kept, "versions": versions}, indent=1, sort_keys=True),
        )
        freed = 0
        for e in dropped.values():
            path = member(folder, e["file"])
            if path.is_file():
                freed += path.stat().st_size
                path.unlink()
    return {"removed": sorted(dropped), "bytes": freed}
