"""The options of an ingest (:data:`INGEST_PARAMS`) and the check of one file's labels."""

from __future__ import annotations

from ..core.body import CLIP_STROKES, RECORDED, condition_param
from ..core.errors import InputError
from ..core.params import Param, table
from ..core.processes import EXECUTORS
from ..library.versions import check_name

__all__ = ["EXECUTORS", "INGEST_PARAMS", "check_labels"]


#: The options of an ingest (``mocapdb ingest``); per-file labels (a manifest) override
#: ``condition``, ``subject`` and ``stroke``.
INGEST_PARAMS: dict[str, Param] = table(
    condition_param("condition", None, "capture condition (or --manifest)", optional=True),
    Param("subject", None, "subject id (or --manifest)", optional=True),
    Param("stroke", "crawl", "stroke", {s: s if s != "other" else "anything else" for s in CLIP_STROKES}),
    Param(
        "jobs",
        1,
        "worker processes (with --executor dask and no --scheduler, local Dask workers)",
        low=1,
        high=256,
        type=int,
    ),
    Param("executor", "local", "where the per-file work runs", EXECUTORS),
    Param(
        "scheduler",
        None,
        "Dask scheduler address, e.g. tcp://host:8786 (files readable there at the same paths)",
        optional=True,
    ),
    Param("force", False, "re-ingest files already in the library", type=bool),
    Param("strict", False, "fail the whole ingest on any bad file", type=bool),
    Param(
        "wrist", "left", "wrist of a one-watch format", {"left": "the left wrist", "right": "the right wrist"}
    ),
)


def check_labels(what: dict, where: str | None = None, given: bool = True) -> None:
    """Refuse a bad subject, condition or stroke with one line; a missing subject or
    condition is an error for a file (``given``), not for an argument left to a manifest."""
    for k in ("subject", "condition"):
        if what[k] is None and given:
            raise InputError(f"no {k} given for this file (--{k}, or a manifest entry)", where)
    try:
        if what["condition"] not in (None, RECORDED):  # recorded: what a --format ingest makes
            INGEST_PARAMS["condition"].check(what["condition"])
        INGEST_PARAMS["stroke"].check(what["stroke"])
    except InputError as exc:
        raise InputError(exc.problem, where) from None
    if what["subject"] is not None:
        try:
            check_name("subject id", what["subject"])
        except InputError as exc:
            raise InputError(exc.problem, where) from None
