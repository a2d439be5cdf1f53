"""Worker processes of ``suf datagen --workers N``: deaf to Ctrl-C, and dead with their parent.

Kept free of heavy imports: a spawned worker imports this module before anything else, so
that it is protected from its first moment.

- **Ctrl-C.** A terminal sends SIGINT to the whole process group. The parent stops the
  pool itself (it cancels the queued shards and terminates the workers); a worker that
  also got it would print a traceback of its own, or, inside a shard, report an error
  and take the next shard. Workers are started with SIGINT blocked
  (:func:`workers_inherit_no_ctrl_c`: the mask is inherited through fork and exec, so it
  covers the seconds of imports before any Python code of theirs runs) and then ignore it.
- **Parent death.** After ``kill -9`` of the parent nobody terminates the workers. On
  Linux each worker asks the kernel for SIGKILL when its parent dies
  (``prctl(PR_SET_PDEATHSIG)``): immediate, even inside a long C call (IPOPT, Clarabel)
  that holds the GIL, which a polling thread could not interrupt. Elsewhere, or if prctl
  is unavailable, a daemon thread polls ``os.getppid()`` instead.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import sys
import threading
import time
from collections.abc import Iterator

PR_SET_PDEATHSIG = 1
"""``prctl`` option of ``<linux/prctl.h>``: the signal a process gets when its parent dies."""
POLL_SECONDS = 0.5


@contextlib.contextmanager
def workers_inherit_no_ctrl_c() -> Iterator[None]:
    """Block SIGINT in this thread while workers are started: they inherit the mask; a Ctrl-C here waits.

    A SIGINT that arrives meanwhile is delivered when the block ends (KeyboardInterrupt as usual).
    """
    if not hasattr(signal, "pthread_sigmask"):
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def start_worker(parent: int) -> None:
    """Pool initializer: ignore Ctrl-C and exit when process ``parent`` (the one that started us) dies."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})  # a pending Ctrl-C is now ignored
    if not _kernel_kills_us_with_parent():
        threading.Thread(target=_watch_parent, args=(parent,), name="parent-watch", daemon=True).start()
    if os.getppid() != parent:  # the parent died before we could ask
        os._exit(1)


def _kernel_kills_us_with_parent() -> bool:
    """Linux: SIGKILL on the parent's death (``prctl``); False where that is not available."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def _watch_parent(parent: int) -> None:
    while os.getppid() == parent:
        time.sleep(POLL_SECONDS)
    os._exit(1)
