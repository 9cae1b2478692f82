"""The ``gaitopt`` command line: :func:`main` and the registered commands (see :mod:`~gaitopt.cli.core`)."""
from . import machine_cmds, solve_cmds, export_cmds, sweep_cmd, verify_cmd, simulate_cmd, cache_cmd  # noqa: F401  (registers them, in help order)
from .core import EXIT_CODES, build_parser, command, error_message, exit_code, main, write_atomic

__all__ = ["main", "command", "build_parser", "exit_code", "error_message", "write_atomic", "EXIT_CODES"]
