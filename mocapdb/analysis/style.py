"""The style model as an analysis uses it: the library's stored model of its version, or
one fitted now (:func:`style_model`), and :func:`confusion` to score predictions.

The model itself is :class:`mocapdb.library.style.StyleModel` (stored with each library
version, :mod:`mocapdb.library.style`); its features are
:mod:`mocapdb.signals.style`'s. Both are re-exported here.
"""

from __future__ import annotations

import time

import numpy as np

from ..library.style import StyleModel, load_style_model, style_entry
from ..query import Library
from ..signals.style import STYLE_FEATURES, canonical_frame, spec_hash, stroke_features, strokes_features

__all__ = [
    "STYLE_FEATURES",
    "StyleModel",
    "canonical_frame",
    "confusion",
    "spec_hash",
    "stroke_features",
    "strokes_features",
    "style_model",
]


def style_model(lib: Library) -> tuple[StyleModel, str | None]:
    """``lib``'s style model: the one stored with its version, else (none stored: a library
    from before models were stored, or fitted with another scikit-learn) one fitted now,
    with a note saying so and how to store it. A library with excluded ids always fits
    (its stored model learnt from them). A damaged stored model is a
    :class:`~mocapdb.core.errors.LibraryError`."""
    if not lib.exclude:
        stored = load_style_model(lib.store, lib.version)
        if stored is not None:
            return stored, None
    t = time.perf_counter()
    model = StyleModel.fit(lib)
    if lib.exclude:
        return model, None
    old = style_entry(lib.store, lib.version)
    what = (
        "has no stored style model"
        if old is None
        else "has a style model stored for an older feature spec (this mocapdb's: see style_features)"
    )
    return model, (
        f"the library's version {lib.version} {what}: fitted now in "
        f"{time.perf_counter() - t:.1f} s (`mocapdb index {lib.store.path}` stores it)"
    )


def confusion(truth: list[str], predicted: list[str], styles: tuple[str, ...]) -> dict:
    """Accuracy, per-style recall and the confusion matrix (rows truth, columns predicted;
    pairs naming another style are left out)."""
    idx = {s: i for i, s in enumerate(styles)}
    pairs = [(t, p) for t, p in zip(truth, predicted, strict=True) if t in idx and p in idx]
    if pairs:
        from sklearn.metrics import confusion_matrix  # here: its import is slow (~0.9 s)

        m = confusion_matrix([t for t, _ in pairs], [p for _, p in pairs], labels=list(styles))
    else:
        m = np.zeros((len(styles), len(styles)), dtype=np.int64)
    total = m.sum()
    return {
        "styles": list(styles),
        "accuracy": round(float(np.trace(m) / total), 4) if total else None,
        "recall": {
            s: (round(float(m[i, i] / m[i].sum()), 4) if m[i].sum() else None) for s, i in idx.items()
        },
        "matrix": m.tolist(),
        "segments": int(total),
    }
