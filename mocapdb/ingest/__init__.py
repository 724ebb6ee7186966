"""Ingest: BVH files of ground MoCap into a versioned motion library (see DESIGN.md).

The pipeline (align by condition → simulate sensors → segment → features → commit) is
built on :func:`mocapdb.bvh.read_motion`; the store and indexes arrive with it.
"""
