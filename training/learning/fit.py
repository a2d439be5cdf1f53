"""Fitting a :class:`~surrogate.network.torch_module.SufMLP`: Adam on standardised targets, early stopping."""

from __future__ import annotations

import copy
from dataclasses import dataclass, field

import numpy as np
import torch
from tqdm import tqdm

from surrogate.errors import SolverFailed
from surrogate.network.torch_module import SufMLP
from training.learning.config import FitConfig


@dataclass
class FitHistory:
    """Per-epoch losses (mean squared error of the standardised target)."""

    train: list[float] = field(default_factory=list)
    val: list[float] = field(default_factory=list)
    best_epoch: int = -1
    stopped_early: bool = False


def _loss(model: SufMLP, X: torch.Tensor, y: torch.Tensor, w: torch.Tensor) -> torch.Tensor:
    """Weighted mean squared error of the standardised target (weights sum-normalised)."""
    return torch.sum(w * ((model(X) - y) / model.y_std) ** 2) / torch.sum(w)


def _gradient_loss(model: SufMLP, X, V, Y, M, scale: float) -> torch.Tensor:
    """Mean squared error of the directional derivatives ``∇ρ̂(x) · v`` against their labels."""
    if float(M.sum()) == 0:
        return torch.zeros((), dtype=X.dtype, device=X.device)
    X = X.detach().requires_grad_(True)
    (grad,) = torch.autograd.grad(model(X).sum(), X, create_graph=True)
    pred = torch.einsum("bn,bpn->bp", grad, V)
    return torch.sum(M * ((pred - Y) / scale) ** 2) / torch.sum(M)


def _sobolev_terms(cfg: FitConfig, gradients, as_t) -> tuple | None:
    """``(J_φ u, dρ/du, mask, scale)`` tensors of the gradient labels; None without Sobolev training."""
    if not (cfg.sobolev > 0 and gradients is not None and np.isfinite(gradients[1]).any()):
        return None
    V, Y = gradients
    return as_t(V), as_t(np.nan_to_num(Y)), as_t(np.isfinite(Y).astype(float)), float(np.nanstd(Y)) or 1.0


def _epoch(model: SufMLP, opt, order: torch.Tensor, rows: tuple, cfg: FitConfig, sobolev: tuple | None
           ) -> float:  # fmt: skip
    """One pass over the training ``rows`` ``(X, y, w)`` in the batches of ``order``; the weighted loss sum.

    ``sobolev``: ``(J_φ u, dρ/du, mask, scale)`` of the gradient labels, or None for values only.
    """
    Xt, yt, wt = rows
    total = 0.0
    for start in range(0, Xt.shape[0], cfg.batch):
        idx = order[start : start + cfg.batch]
        opt.zero_grad()
        loss = _loss(model, Xt[idx], yt[idx], wt[idx])
        if sobolev:
            Gv, Gy, Gm, g_scale = sobolev
            loss = loss + cfg.sobolev * _gradient_loss(model, Xt[idx], Gv[idx], Gy[idx], Gm[idx], g_scale)
        loss.backward()
        opt.step()
        model.project()
        total += float(loss.detach()) * float(wt[idx].sum())
    return total


def fit(
    model: SufMLP,
    X_train: np.ndarray,
    y_train: np.ndarray,
    X_val: np.ndarray,
    y_val: np.ndarray,
    cfg: FitConfig,
    progress: bool = True,
    w_train: np.ndarray | None = None,
    w_val: np.ndarray | None = None,
    desc: str = "train",
    gradients: tuple[np.ndarray, np.ndarray] | None = None,
) -> FitHistory:
    """Train ``model`` in place; it ends with the weights of the best validation epoch.

    ``w_train``, ``w_val``: per-row weights of the loss (default: all 1). ``gradients``:
    the training rows' ``(J_φ u, dρ/du)`` (:class:`~training.learning.data.TrainingData`); with
    ``cfg.sobolev`` > 0 the loss adds ``sobolev · mean((∇ρ̂ · J_φ u − dρ/du)² / s²)`` over the
    labelled directions, ``s`` their standard deviation. Early stopping reads the value loss.
    :class:`~surrogate.errors.SolverFailed` if no epoch had a finite validation loss: the
    untrained network is never returned as a trained one.
    """
    torch.manual_seed(cfg.seed)
    device = torch.device(cfg.device)
    model.to(device)
    as_t = lambda a: torch.as_tensor(a, dtype=torch.float64, device=device)  # noqa: E731
    Xt, yt, Xv, yv = as_t(X_train), as_t(y_train), as_t(X_val), as_t(y_val)
    wt = as_t(np.ones(len(y_train)) if w_train is None else w_train)
    wv = as_t(np.ones(len(y_val)) if w_val is None else w_val)
    sobolev = _sobolev_terms(cfg, gradients, as_t)
    opt = torch.optim.AdamW(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    sched = torch.optim.lr_scheduler.ReduceLROnPlateau(opt, factor=0.5, patience=cfg.patience // 4)
    gen = torch.Generator(device="cpu").manual_seed(cfg.seed)
    history, best, best_state = FitHistory(), float("inf"), copy.deepcopy(model.state_dict())
    bar = tqdm(range(cfg.epochs), desc=desc, unit="epoch", disable=not progress)
    for epoch in bar:
        model.train()
        order = torch.randperm(Xt.shape[0], generator=gen).to(device)
        total = _epoch(model, opt, order, (Xt, yt, wt), cfg, sobolev)
        model.eval()
        with torch.no_grad():
            val = float(_loss(model, Xv, yv, wv))
        history.train.append(total / float(wt.sum()))
        history.val.append(val)
        sched.step(val)
        if val < best:
            best, best_state, history.best_epoch = val, copy.deepcopy(model.state_dict()), epoch
        bar.set_postfix(train=f"{history.train[-1]:.2e}", val=f"{val:.2e}", best=f"{best:.2e}")
        if epoch - history.best_epoch >= cfg.patience:
            history.stopped_early = True
            break
    model.to("cpu")
    if history.best_epoch < 0:
        raise SolverFailed(
            f"{desc}: training diverged, the validation loss was NaN or inf in all {len(history.val)} epochs "
            f"(lr {cfg.lr:g}); nothing was written: lower --lr or check the data"
        )
    model.load_state_dict(best_state)
    return history


__all__ = ["FitConfig", "FitHistory", "fit"]
