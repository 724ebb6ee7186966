"""Measurement on top of the query layer: metrics and baselines, studies, swim
analysis, augmentation and the demo."""
