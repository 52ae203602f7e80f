"""The `gyroval` command line: ``main`` (the console script ``gyroval.validation.cli:main``) and
``build_parser`` (validation.cli.main), one module per command, what they share (``common``,
``inputs``: the input checks, ``console``: stdout, errors and exit codes)."""

from gyroval.validation.cli.main import build_parser, main

__all__ = ["build_parser", "main"]
