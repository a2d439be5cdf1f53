"""``suf info``: the package, the machine and this process's thread pools (what a benchmark ran with)."""

from __future__ import annotations

import argparse
import json
import platform
import sys
from importlib import metadata

from trajopt.reports.tables import markdown_table


def cmd_info(args: argparse.Namespace) -> int:
    """Print versions, the CPU and every loaded thread pool; ``--torch`` loads torch first."""
    from bench.machine import cpu_model, thread_pools

    if args.torch:
        import torch  # noqa: F401  (so that its pool is listed)
    import scipy.linalg  # noqa: F401  (numpy's and scipy's BLAS, as every command loads them)

    pools = thread_pools()
    info = {"robust-suf": metadata.version("robust-suf"), "python": platform.python_version(),
            "cpu": cpu_model(), "threads": getattr(args, "threads", 1), "pools": pools}  # fmt: skip
    if args.json == "-":  # standard output holds the JSON alone
        json.dump(info, sys.stdout, indent=2)
        print()
        return 0
    print(markdown_table(("", "value"), [(k, info[k]) for k in ("robust-suf", "python", "cpu", "threads")]))
    print("\n" + markdown_table(("library", "API", "threads"), [tuple(p.values()) for p in pools]))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(info, fh, indent=2)
    return 0


def register(sub, bench_sub) -> None:
    """Add ``suf info``."""
    from training.cli.threads import add_threads_argument

    p = sub.add_parser("info", help="versions, CPU and the thread pools a command runs with")
    p.add_argument("--torch", action="store_true", help="load torch first, to list its pool")
    p.add_argument("--json", help="also write the information as JSON here ('-': standard output)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --json file")
    add_threads_argument(p)
    p.set_defaults(func=cmd_info, outputs={"json": "file"})
