"""Surrogate inference against the exact SUF solve, per state (part of ``suf bench compare``)."""

from __future__ import annotations

import time

import numpy as np

from surrogate.checkpoint import load_ensemble
from surrogate.cost import SurrogateCost
from trajopt.model.robots import Robot
from trajopt.transcription.surrogate_binding import state_features


def inference_timing(robot: Robot, surrogate: SurrogateCost, records_states: list, n: int) -> dict:
    """Per-state seconds: exact SUF solve, single surrogate call, batched surrogate call (CPU)."""
    import torch

    from trajopt.suf.affine import SufBatchSolver

    solver = SufBatchSolver(robot)
    exact = [solver.solve(s, explain=False) for s in records_states]  # with kinematics and assembly
    exact_s = float(np.median([r.wall_time for r in exact]))
    features = state_features(surrogate, robot, records_states)
    X = np.tile(features, (n // len(records_states) + 1, 1))[:n]
    Xt = torch.as_tensor(X)
    members, _, _ = load_ensemble(surrogate.path)  # the PyTorch form, timed as a user would call it

    def model(x):  # the ensemble's mean: every member is evaluated
        return sum(m(x) for m in members) / len(members)

    with torch.no_grad():
        model(Xt[:1])
        single = []
        for k in range(200):
            t0 = time.perf_counter()
            model(Xt[k : k + 1])
            single.append(time.perf_counter() - t0)
        batched = []
        for _ in range(5):
            t0 = time.perf_counter()
            model(Xt)
            batched.append(time.perf_counter() - t0)
    single_s, batch_s = float(np.median(single)), float(min(batched)) / n
    return {"exact_suf_s": exact_s, "surrogate_single_s": single_s, "surrogate_batched_s": batch_s,
            "batch": n, "speedup_batched": exact_s / batch_s, "speedup_single": exact_s / single_s,
            "torch_threads": torch.get_num_threads()}  # fmt: skip
