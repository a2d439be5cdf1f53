"""Per-state metrics other than the SUF that planners optimise or are judged by (DESIGN §4.1)."""
