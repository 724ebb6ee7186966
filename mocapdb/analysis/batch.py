"""Many recordings analysed in one run (:func:`analyse_file`, run by
:func:`mocapdb.query.batch.run_many` here, in a process pool or on Dask)."""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

from ..core.cores import capped_threads
from ..core.errors import InputError
from ..query.batch import Outcome, library, read
from ..viz.page import page_html, sensor_signals, write_page
from .analyse import analyse
from .style import StyleModel, style_model

__all__ = ["analyse_file"]


@lru_cache(maxsize=4)
def _style(path: str, version: int | str | None) -> tuple[StyleModel, str | None]:
    return style_model(library(path, version, False))


def analyse_file(
    lib: str,
    version: int | str | None,
    path: str,
    read_options: dict,
    options: dict,
    html: str | None = None,
    threads: int | None = None,
) -> Outcome:
    """:func:`~mocapdb.analysis.analyse.analyse` of the recording at ``path`` (read with
    ``read_options``: ``format``, ``wrist``, ``mounting``) against the library ``lib`` at
    ``version``, with ``options`` (:data:`~mocapdb.analysis.analyse.ANALYSE_PARAMS`); the
    library and its style model are opened once per process. With ``html``, the session
    page of the analysis (laps, turns, rests, each sensor's angular speed) is written there."""
    warnings: list[str] = []
    try:
        with capped_threads(threads):
            rec = read(path, read_options, warnings)
            model, note = _style(str(lib), version)
            out = analyse(library(str(lib), version, False), rec, model=model, **options)
        if note:
            out["warnings"] = [note, *out["warnings"]]
        if html:
            span = (float(rec.t[0]), float(rec.t[-1]))
            page = page_html(
                [], out, f"mocapdb · {Path(path).name}", duration=span, signals=sensor_signals(rec)
            )
            write_page(html, page)
        return Outcome(path, out, None, warnings + out["warnings"])
    except InputError as exc:
        return Outcome(path, None, str(exc), warnings)
