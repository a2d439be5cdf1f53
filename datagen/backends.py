"""Where a ``suf datagen`` run's shards are built: this process, a process pool, or a Ray cluster.

Each backend streams the manifest entries of finished shards; closing the stream (Ctrl-C, an error) stops
its workers at once. A Ray connection (:func:`ray_session`) may outlive one stream: ``suf learn`` joins
its cluster once and builds every dataset of the run (its round plans included) on it.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from multiprocessing import get_context

from datagen.workers import start_worker, workers_inherit_no_ctrl_c
from surrogate.errors import InvalidConfig, MissingDependency, SufError


class WorkerDied(SufError, RuntimeError):
    """A worker process died (killed, out of memory) before it returned its shard."""


def process_pool(work: Callable[[object], dict], jobs: list, workers: int) -> Iterator[dict]:
    """``work`` of each job on ``workers`` processes, stopped at once by an exception or closing the stream.

    Workers never see Ctrl-C (the parent stops them) and die with the parent (:mod:`datagen.workers`).
    """
    pool = ProcessPoolExecutor(max_workers=min(workers, max(len(jobs), 1)), mp_context=get_context("spawn"),
                               initializer=start_worker, initargs=(os.getpid(),))  # fmt: skip
    try:
        try:
            with workers_inherit_no_ctrl_c():  # every worker starts on submit
                futures = [pool.submit(work, j) for j in jobs]
            for f in as_completed(futures):
                entry = f.result()
                yield entry
        except BrokenProcessPool as exc:  # a worker died, while the shards were handed out or later
            raise WorkerDied(f"a datagen worker process died ({exc}); the finished shards are kept: "
                             "run the same command again to resume") from None  # fmt: skip
    except BaseException:
        _stop(pool)
        raise
    pool.shutdown(wait=True)


def _stop(pool: ProcessPoolExecutor) -> None:
    """Cancel the queued shards and terminate the workers now.

    A shard a worker was writing is a hidden temporary file, removed on resume.
    """
    processes = list((pool._processes or {}).values())  # noqa: SLF001 (no public handle before 3.14)
    pool.shutdown(wait=False, cancel_futures=True)
    for p in processes:
        with contextlib.suppress(Exception):
            p.terminate()
    for p in processes:
        with contextlib.suppress(Exception):
            p.join(timeout=10)


BACKENDS = ("process", "ray")
"""Where jobs run: local processes (or this one) or a Ray cluster."""


def check_backend(backend: str, address: str | None) -> None:
    """:class:`InvalidConfig` for an unknown backend, or an ``address`` given without the ray backend."""
    if backend not in BACKENDS:
        raise InvalidConfig(f"backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
    if address is not None and backend != "ray":
        raise InvalidConfig(f"--address {address} is a Ray cluster's address: it needs --backend ray")


def ray_connect(workers: int, address: str | None):
    """Import Ray and start (or join, at ``address``) its cluster; one clear error if it cannot."""
    try:
        import ray
    except ImportError as exc:
        raise MissingDependency("the ray backend needs Ray: pip install 'robust-suf[ray]'") from exc
    local = address in (None, "local")
    try:
        ray.init(address=address, num_cpus=workers if local else None, ignore_reinit_error=True,
                 include_dashboard=False, log_to_driver=False)  # fmt: skip
    except Exception as exc:  # ConnectionError, a bad address, a cluster that does not answer
        ray.shutdown()
        where = "start a local Ray cluster" if local else f"connect to the Ray cluster at --address {address}"
        cause = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        raise InvalidConfig(f"cannot {where}: {cause}") from None
    return ray


@contextlib.contextmanager
def ray_session(workers: int, address: str | None) -> Iterator[object]:
    """Ray joined (:func:`ray_connect`) for the block, shut down when it ends, also on an error or Ctrl-C."""
    ray = ray_connect(workers, address)
    try:
        yield ray
    finally:
        ray.shutdown()


def ray_stream(ray, work: Callable[[object], dict], jobs: list) -> Iterator[dict]:
    """``work`` of each job on the cluster :func:`ray_connect` joined, in the order they finish.

    Closing the stream early (Ctrl-C, an error) cancels the jobs not yet returned.
    """
    remote = ray.remote(num_cpus=1)(work)
    pending = [remote.remote(j) for j in jobs]
    try:
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            yield ray.get(done[0])
    finally:
        for ref in pending:
            with contextlib.suppress(Exception):
                ray.cancel(ref, force=True)


def serial(work: Callable[[object], dict], jobs: list) -> Iterator[dict]:
    """``work`` of each job in this process, in order."""
    for j in jobs:
        yield work(j)
