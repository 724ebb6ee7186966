"""mocapdb: a motion-matching database for swimming.

Ground motion capture (BVH) of mimed strokes goes in; six inertial sensors worn by a
swimmer come in as a query; out comes a full-body animation in the swim frame. The
conventions (swim frame, skeleton, sensors) are in ``docs/design.md``, the package's
layers in ``docs/architecture.md``.

The names below are the public API; the query layer (faiss, Delta Lake) and the analysis
load on first use, so ``import mocapdb`` stays light.
"""

from .core.errors import BVHError, InputError, LibraryError, RigError
from .core.skeleton import BONES, Motion, RigProfile, Skeleton, detect_profile, load_profile
from .io.bvh import read_bvh
from .io.bvh_writer import write_bvh
from .io.motion import read_motion

__version__ = "0.1.0"

#: Names the package hands out on first use: name → module.
_LAZY = {
    "Library": "mocapdb.query",
    "Match": "mocapdb.query",
    "ReconstructOptions": "mocapdb.query",
    "Reconstruction": "mocapdb.query",
    "report_text": "mocapdb.query.report",
    "Recording": "mocapdb.io.recording",
    "ColumnMap": "mocapdb.io.columns",
    "read_recording": "mocapdb.io.recording_files",
    "read_dataframe": "mocapdb.io.recording_files",
    "write_recording": "mocapdb.io.recording_files",
    "calibrate_mounting": "mocapdb.io.calibration",
    "ingest": "mocapdb.ingestion",
    "read_manifest": "mocapdb.ingestion",
    "Store": "mocapdb.library.store",
    "verify_library": "mocapdb.library.verify",
    "build_indexes": "mocapdb.library.build",
    "synthesize": "mocapdb.synth.swimmer",
    "random_subject": "mocapdb.synth.library",
    "write_library": "mocapdb.synth.library",
    "simulate": "mocapdb.signals.simulate",
    "SimulateOptions": "mocapdb.signals.simulate",
    "analyse": "mocapdb.analysis.analyse",
    "label_laps": "mocapdb.analysis.analyse",
    "score_laps": "mocapdb.analysis.analyse",
    "StyleModel": "mocapdb.analysis.style",
    "evaluate_methods": "mocapdb.analysis.evaluate",
    "evaluate_takes": "mocapdb.analysis.studies",
    "inter_person_study": "mocapdb.analysis.studies",
    "recorded_study": "mocapdb.analysis.studies",
    "augment_library": "mocapdb.analysis.augment",
    "augmented_clips": "mocapdb.analysis.augment",
    "render": "mocapdb.viz.figures",
    "bouts_figure": "mocapdb.viz.figures",
    "overlay_strip": "mocapdb.viz.figures",
    "recorded_study_figure": "mocapdb.viz.figures",
}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value  # found once
        return value
    raise AttributeError(f"module 'mocapdb' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *_LAZY})


__all__ = [
    "BONES",
    "BVHError",
    "ColumnMap",
    "InputError",
    "Library",
    "LibraryError",
    "Match",
    "Motion",
    "ReconstructOptions",
    "Reconstruction",
    "Recording",
    "RigError",
    "RigProfile",
    "SimulateOptions",
    "Skeleton",
    "Store",
    "StyleModel",
    "__version__",
    "analyse",
    "augment_library",
    "augmented_clips",
    "bouts_figure",
    "build_indexes",
    "calibrate_mounting",
    "detect_profile",
    "evaluate_methods",
    "evaluate_takes",
    "ingest",
    "inter_person_study",
    "label_laps",
    "load_profile",
    "overlay_strip",
    "random_subject",
    "read_bvh",
    "read_dataframe",
    "read_manifest",
    "read_motion",
    "read_recording",
    "recorded_study",
    "recorded_study_figure",
    "render",
    "report_text",
    "score_laps",
    "simulate",
    "synthesize",
    "verify_library",
    "write_bvh",
    "write_library",
    "write_recording",
]
