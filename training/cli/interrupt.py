"""The one line ``suf`` prints on Ctrl-C, shared by the entry point and :func:`training.cli.main.main`.

It sits in its own light module so that the entry point (which imports ``main`` only when it
runs) and ``main`` both read it without importing each other.
"""

INTERRUPTED = "error: interrupted (outputs are written whole or not at all; finished dataset shards are kept)"
