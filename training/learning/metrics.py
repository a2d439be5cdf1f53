"""Error metrics of a surrogate on a split, and its parity plot."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def regression_metrics(y: np.ndarray, pred: np.ndarray) -> dict[str, float]:
    """MAE, RMSE and max error [N], R², the target's range and RMSE as a share of it."""
    err = pred - y
    rmse = float(np.sqrt(np.mean(err**2)))
    span = float(y.max() - y.min()) if y.size else float("nan")
    ss = float(np.sum((y - y.mean()) ** 2))
    return {
        "rows": int(y.size),
        "mae": float(np.mean(np.abs(err))),
        "rmse": rmse,
        "max_error": float(np.max(np.abs(err))),
        "r2": 1.0 - float(np.sum(err**2)) / ss if ss > 0 else float("nan"),
        "range": span,
        "rmse_over_range": rmse / span if span > 0 else float("nan"),
    }


def metrics_by(y: np.ndarray, pred: np.ndarray, labels: np.ndarray) -> dict[str, dict[str, float]]:
    """:func:`regression_metrics` per label (source, or objective)."""
    return {str(lab): regression_metrics(y[labels == lab], pred[labels == lab]) for lab in np.unique(labels)}


def parity_plot(y: np.ndarray, pred: np.ndarray, labels: np.ndarray, path: Path, title: str) -> Path:
    """Predicted vs exact SUF, coloured by label."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 5))
    for lab in np.unique(labels):
        m = labels == lab
        ax.scatter(y[m], pred[m], s=4, alpha=0.5, label=f"{lab} ({m.sum()})")
    lo, hi = float(min(y.min(), pred.min())), float(max(y.max(), pred.max()))
    ax.plot([lo, hi], [lo, hi], "k--", lw=1)
    ax.set_xlabel("exact SUF ρ [N]")
    ax.set_ylabel("surrogate ρ̂ [N]")
    ax.set_title(title)
    ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def gradient_metrics(models, X: np.ndarray, V: np.ndarray, Y: np.ndarray) -> dict:
    """Error of the ensemble's directional derivatives ``∇ρ̂ · J_φ u`` against the exact ``dρ/du``."""
    from surrogate.network.explicit import mlp_derivatives
    from surrogate.network.torch_module import mlp_arrays

    mask = np.isfinite(Y)
    if not mask.any():
        return {"directions": 0}
    grad = np.mean([mlp_derivatives(mlp_arrays(m), X, hessian=False).gradient for m in models], axis=0)
    pred = np.einsum("kn,kpn->kp", grad, V)
    err = (pred - Y)[mask]
    return {"directions": int(mask.sum()), "rmse": float(np.sqrt(np.mean(err**2))),
            "rmse_over_std": float(np.sqrt(np.mean(err**2)) / (np.std(Y[mask]) or 1.0)),
            "sign_agreement": float(np.mean(np.sign(pred[mask]) == np.sign(Y[mask])))}  # fmt: skip
