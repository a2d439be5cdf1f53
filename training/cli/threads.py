"""Thread pools of the ``suf`` process: one thread unless a command's ``--threads N`` asks for more.

On small problems and shared 2-core machines, multi-threaded BLAS and torch are slower than
one thread (DESIGN §8). The entry point (:mod:`training.cli.entry`) sets the environment of
every pool to one thread before anything is imported, so that numpy's and scipy's OpenBLAS,
torch and the processes a command spawns all start with one. :func:`limit_threads` then
applies the command's own count with ``threadpoolctl`` and ``torch.set_num_threads``; for
more than one thread it loads the pools first (numpy, scipy, torch), so that none loads
later with the environment's one. The environment stays at one: worker processes keep one.
"""

from __future__ import annotations

import os
import sys

THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS",
                    "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS")  # fmt: skip
"""Environment variables that size a thread pool when its library loads."""

MAX_THREADS = 256


def set_thread_environment(threads: int) -> None:
    """Size every pool that loads from now on (this process and its children) to ``threads``."""
    for name in THREAD_VARIABLES:
        os.environ[name] = str(threads)


def limit_threads(threads: int) -> None:
    """Size this process's pools to ``threads`` (threadpoolctl, torch); more than one loads them first."""
    from threadpoolctl import threadpool_limits

    if threads > 1:
        import scipy.linalg  # noqa: F401  (loads numpy's and scipy's BLAS)
        import torch  # noqa: F401
    threadpool_limits(limits=threads)
    torch = sys.modules.get("torch")
    if torch is not None:
        torch.set_num_threads(threads)


def stop_progress_monitor() -> None:
    """Turn off tqdm's monitor thread: a second Ctrl-C could interrupt it at exit, printing a traceback.

    The monitor only shortens the refresh of stalled bars; every bar still updates on each step.
    """
    import tqdm

    tqdm.tqdm.monitor_interval = 0


def add_threads_argument(parser) -> None:
    """``--threads N`` on a command where more threads help (training, large batched inference)."""
    from training.cli.common import bounded_int

    parser.add_argument("--threads", type=bounded_int(1, MAX_THREADS), default=1,
                        help="BLAS and torch threads of this process (workers keep one)")  # fmt: skip
