"""Redraw a benchmark's figure from the JSON it wrote, without measuring again.

``python -m bench.redraw bench/trajopt.json bench/chapter3.json [--format pdf]`` writes each
figure beside its JSON (``bench/trajopt.png`` …). The gap histogram needs the labelled datasets
(its JSON keeps only the summary), so ``suf bench gap`` redraws it.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from trajopt.reports.figures import FIGURE_FORMATS, figure_format_of_run, figure_path


def _trajopt(payload: dict, path: Path) -> Path:
    from bench.transcription import SolveRow
    from bench.transcription_plot import growth_png

    return growth_png({**payload, "rows": [SolveRow(**r) for r in payload["rows"]]}, path)


def _chapter3(payload: dict, path: Path) -> Path:
    from bench.chapter3 import plot_profiles

    return plot_profiles(payload, path)


REDRAWABLE = {"trajopt": _trajopt, "chapter3": _chapter3}
"""JSON stem prefix → the function that redraws its figure from the JSON's payload."""


def redraw(json_path: str | Path) -> Path:
    """Redraw the figure of one benchmark JSON beside it (in this run's figure format); returns its path."""
    json_path = Path(json_path)
    kind = next((k for k in REDRAWABLE if json_path.stem.startswith(k)), None)
    if kind is None:
        raise ValueError(f"{json_path}: no figure is redrawn from it (redrawable: "
                         f"{', '.join(f'{k}*.json' for k in REDRAWABLE)})")  # fmt: skip
    payload = json.loads(json_path.read_text())
    return REDRAWABLE[kind](payload, figure_path(json_path))


def main(argv: list[str] | None = None) -> int:
    """Command line: redraw each JSON's figure."""
    parser = argparse.ArgumentParser(prog="python -m bench.redraw", description=__doc__.splitlines()[0])
    parser.add_argument("json", nargs="+", help="benchmark JSON files (trajopt*.json, chapter3*.json)")
    parser.add_argument("--format", choices=FIGURE_FORMATS, default="png", help="figure file format")
    args = parser.parse_args(argv)
    with figure_format_of_run(args.format):
        for path in args.json:
            print(f"written: {redraw(path)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
