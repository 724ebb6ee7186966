"""Query: an IMU recording → matched library segments → full-body reconstruction.

Modules, in the order a query runs through them: :mod:`.ground` (the library version read
for matching), :mod:`.match` (matches and their weights), :mod:`.pipeline` (the run, one
reconstructor per part kind), :mod:`.reconstruct` (the seed's equations), :mod:`.report`
(swim metrics), :mod:`.result` (the reconstruction and its files); :mod:`.options` (the
parameter table) and :mod:`.library` (the :class:`Library` API). Segments and features come
from :mod:`mocapdb.signals.parts`, the same code as ingest.
"""

from ..core.body import DEFAULT_POLICY
from .library import Library
from .match import Match
from .options import RECONSTRUCT_PARAMS, ReconstructOptions
from .result import Reconstruction

__all__ = ["DEFAULT_POLICY", "RECONSTRUCT_PARAMS", "Library", "Match", "ReconstructOptions", "Reconstruction"]
