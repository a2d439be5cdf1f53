"""The installed ``suf`` script: one thread per pool, and Ctrl-C at any moment is one line and exit 130.

The thread environment is set here, before numpy or any other library is imported: a pool
reads it when its library loads (:mod:`training.cli.threads`).
"""

from __future__ import annotations

import os
import sys

from training.cli.interrupt import INTERRUPTED
from training.cli.threads import set_thread_environment

__all__ = ["INTERRUPTED", "run"]


def run() -> int:
    """Import and run :func:`training.cli.main.main`, turning Ctrl-C into one line and exit 130."""
    set_thread_environment(1)
    try:
        from training.cli.main import main

        code = main()
        sys.stdout.flush()  # a closed pipe (``suf … | head``) shows here, inside the handler below
        return code
    except BrokenPipeError:  # the reader went away: stop quietly, as a Unix filter does
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141  # 128 + SIGPIPE, what a shell reports for a filter killed by a closed pipe
    except KeyboardInterrupt:
        print(INTERRUPTED, file=sys.stderr)
        return 130
    except ImportError as exc:  # Ctrl-C inside a compiled module's initialisation (highspy, pinocchio)
        if isinstance(exc.__cause__, KeyboardInterrupt) or isinstance(exc.__context__, KeyboardInterrupt):
            print(INTERRUPTED, file=sys.stderr)
            return 130
        raise


if __name__ == "__main__":
    sys.exit(run())
