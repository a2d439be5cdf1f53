"""How a benchmark ran: the CPU, Python and the thread pools, one line stamped on every table."""

from __future__ import annotations

import os
import platform
import sys
from pathlib import Path


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo``), else the platform's processor or machine."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def run_conditions() -> str:
    """``CPU, N cores, Python X, BLAS threads …, torch threads …`` of this process, as it is now."""
    pools = thread_pools()
    blas = sorted({p["threads"] for p in pools if p["library"] != "torch"})
    torch = [p["threads"] for p in pools if p["library"] == "torch"]
    parts = [cpu_model(), f"{os.cpu_count()} cores", f"Python {platform.python_version()}",
             "BLAS threads " + ("/".join(map(str, blas)) or "none loaded")]  # fmt: skip
    if torch:
        parts.append(f"torch threads {torch[0]}")
    return ", ".join(parts)


def run_line() -> str:
    """The Markdown line that ends a benchmark table: where it ran, and with how many threads."""
    return f"\nRun on {run_conditions()}.\n"


def thread_pools() -> list[dict]:
    """Every loaded pool as ``{"library", "api", "threads"}``, torch's intra-op pool included if loaded."""
    from threadpoolctl import threadpool_info

    pools = [{"library": os.path.basename(i["filepath"]), "api": i["internal_api"],
              "threads": i["num_threads"]} for i in threadpool_info()]  # fmt: skip
    torch = sys.modules.get("torch")
    if torch is not None:
        pools.append({"library": "torch", "api": "intra-op", "threads": torch.get_num_threads()})
    return pools
