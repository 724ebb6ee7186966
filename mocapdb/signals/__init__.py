"""Sensor signals: virtual sensors on a motion, stroke and kick segmentation, segment
features, and the one per-part pipeline that ingest and query share."""
