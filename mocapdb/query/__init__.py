"""Query: an IMU recording → matched library segments → full-body reconstruction.

Built on the same simulate → segment → feature code as ingest (see DESIGN.md).
"""
