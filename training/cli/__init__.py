"""The ``suf`` command line, one module per command group (:mod:`training.cli.main` assembles them)."""
