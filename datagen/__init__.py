"""Datasets of exact SUF labels (``suf datagen``, ``docs/DATASET.md``).

Sources, labels, schema, storage and the resumable runner.
"""
