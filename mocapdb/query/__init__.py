"""Query: an IMU recording → matched library segments → full-body reconstruction.

Built on the same simulate → segment → feature code as ingest (see DESIGN.md).
"""

from .library import Library, Reconstruction, ReconstructOptions
from .match import DEFAULT_POLICY, Match

__all__ = ["DEFAULT_POLICY", "Library", "Match", "ReconstructOptions", "Reconstruction"]
