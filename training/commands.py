"""The training layer's commands: ``suf train`` and ``suf bench compare``."""

from __future__ import annotations


def register(sub, bench_sub) -> None:
    """Add this layer's sub-commands."""
