"""The installed ``suf`` script: Ctrl-C at any moment, imports included, is one line and exit 130."""

from __future__ import annotations

import sys

INTERRUPTED = "error: interrupted (finished dataset shards and written files are kept)"


def run() -> int:
    """Import and run :func:`training.cli.main.main`, turning Ctrl-C into one line and exit 130."""
    try:
        from training.cli.main import main

        return main()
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
