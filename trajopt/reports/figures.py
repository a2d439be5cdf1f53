"""What every figure of the package shares: the file formats, pyplot, knot axes and outside legends.

A figure's format is the suffix of its file (``png``, ``pdf`` or ``svg``). The commands that
write several figures deep inside a benchmark set it for their run with
:func:`figure_format_of_run`; :func:`figure_path` gives a figure's file in that format.
"""

from __future__ import annotations

import contextlib
import contextvars
from pathlib import Path

from surrogate.files import commit_file, temporary_sibling

INTERVAL_START_LABEL = "interval start [s] (knots 0 … M−2, each with its τ and λ)"
"""The time axis of a per-knot judgement: the SUF is judged at each interval's first knot."""

FIGURE_FORMATS = ("png", "pdf", "svg")
"""The formats a figure can be written in (the suffix of its file)."""

_RUN_FORMAT = contextvars.ContextVar("figure_format", default="png")


def check_format(fmt: str) -> str:
    """``fmt`` when it is one of :data:`FIGURE_FORMATS`; raises ``ValueError`` otherwise."""
    if fmt not in FIGURE_FORMATS:
        raise ValueError(f"figure format {fmt!r} is not one of {', '.join(FIGURE_FORMATS)}")
    return fmt


@contextlib.contextmanager
def figure_format_of_run(fmt: str):
    """Within the ``with`` block, :func:`figure_path` and :func:`figure_suffix` use ``fmt``."""
    token = _RUN_FORMAT.set(check_format(fmt))
    try:
        yield fmt
    finally:
        _RUN_FORMAT.reset(token)


def figure_suffix() -> str:
    """The suffix of this run's figures (``.png`` unless :func:`figure_format_of_run` says otherwise)."""
    return "." + _RUN_FORMAT.get()


def figure_path(path: str | Path) -> Path:
    """``path`` with the suffix of this run's figure format."""
    return Path(path).with_suffix(figure_suffix())


def pyplot():
    """``matplotlib.pyplot`` on the Agg backend (no display needed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def knot_axis(ax, knots) -> None:
    """A log x axis with a plain tick at each knot count (11, 21, 41, 81) and no minor labels."""
    from matplotlib.ticker import FixedLocator, NullFormatter, NullLocator

    values = sorted({int(k) for k in knots})
    ax.set_xscale("log")
    ax.xaxis.set_major_locator(FixedLocator(values))
    ax.set_xticklabels([str(k) for k in values])
    ax.xaxis.set_minor_locator(NullLocator())
    ax.xaxis.set_minor_formatter(NullFormatter())
    if values:
        ax.set_xlim(values[0] / 1.15, values[-1] * 1.15)


def legend_below(fig, axes, ncol: int = 3, fontsize: float = 8, **kwargs) -> None:
    """One legend for the whole figure under its axes, from the labelled artists of ``axes``.

    The figure needs ``layout="constrained"`` (which makes room for the legend); ``kwargs`` go
    to ``fig.legend`` (``markerscale``).
    """
    handles, labels = {}, []
    for ax in axes:
        for h, label in zip(*ax.get_legend_handles_labels()):
            if label not in handles:
                handles[label] = h
                labels.append(label)
    fig.legend([handles[label] for label in labels], labels, loc="outside lower center", ncol=ncol,
               fontsize=fontsize, frameon=False, **kwargs)  # fmt: skip


def legend_right(ax, fontsize: float = 8) -> None:
    """The legend of ``ax`` outside it, on its right."""
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0, fontsize=fontsize,
              frameon=False)  # fmt: skip


def plain_log_y(ax) -> None:
    """A log y axis with plain numbers (``50``, ``200``) as labels, minor labels only where majors are few."""
    from matplotlib.ticker import FuncFormatter, LogFormatter

    ax.set_yscale("log")
    ax.yaxis.set_major_formatter(FuncFormatter(lambda value, _: f"{value:g}"))
    ax.yaxis.set_minor_formatter(LogFormatter(labelOnlyBase=False, minor_thresholds=(2, 0.5)))


def save_figure(fig, path: str | Path, **kwargs) -> None:
    """``fig.savefig(path)`` through a temporary sibling, in this run's figure format.

    A ``.png``/``.pdf``/``.svg`` path takes the suffix of the run's format
    (:func:`figure_format_of_run`, ``png`` by default).
    """
    path = figure_path(path) if Path(path).suffix.lstrip(".") in FIGURE_FORMATS else Path(path)
    part = temporary_sibling(path)
    try:
        fig.savefig(part, format=path.suffix.lstrip(".") or None, **kwargs)
        commit_file(part, path)
    finally:
        part.unlink(missing_ok=True)
