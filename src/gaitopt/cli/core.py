"""The ``gaitopt`` command line.

The registry, the error contract and shared helpers; the commands live in
:mod:`~gaitopt.cli.machine_cmds` (check, export-urdf), :mod:`~gaitopt.cli.solve_cmds`
(solve, analyze, plot) and :mod:`~gaitopt.cli.sweep_cmd` (sweep).

Subcommands live in one table, :data:`_commands`, that maps a command name to
the function adding its parser. To add a command, write that function and
register it with :func:`command`::

    @command("solve")
    def _add_solve(subparsers):
        p = subparsers.add_parser("solve", help="...", description="...")
        p.add_argument("problem", type=Path, metavar="FILE")
        p.set_defaults(run=_run_solve)
        return p

    def _run_solve(args) -> int:
        ...            # raise a GaitoptError on any user error; return the exit code
        return 0

Error contract: :func:`main` is the only place that handles errors. A
:class:`gaitopt.errors.GaitoptError`, an :class:`OSError` or a
:class:`KeyboardInterrupt` raised by a command is printed as one line
``gaitopt: error: <message>`` on stderr, never as a traceback, and mapped to an
exit code by :data:`EXIT_CODES` (the most specific class wins: 1 for a
:class:`~gaitopt.errors.SolveError`, 2 for other gaitopt and OS errors, 130 for
an interrupt). Usage errors found by argparse exit with 2 as argparse does.
An interrupt (Ctrl-C) at any moment prints ``interrupted; nothing written``
(a sweep: the points in flight are not written) and exits 130, also when it
arrives while native code runs (a solver build or IPOPT iterations), where
Python cannot raise: :class:`InterruptGuard` then exits after
:data:`INTERRUPT_GRACE` seconds, waiting for a result folder being written.
Any other exception is a bug and keeps its traceback. ``--traceback`` shows
the traceback of handled errors too.
"""
from __future__ import annotations

import argparse
import contextlib
import os
import signal
import sys
import tempfile
import threading
import time
import warnings
from pathlib import Path
from typing import Callable

from ..errors import GaitoptError, SolveError, shorten

PROG = "gaitopt"

#: Exit code of each handled exception class; the first class in an error's MRO found here applies.
EXIT_CODES: dict[type, int] = {
    SolveError: 1,
    GaitoptError: 2,
    OSError: 2,
    KeyboardInterrupt: 130,
}

#: Command name -> function ``add_parser(subparsers) -> argparse.ArgumentParser``, in help order.
#: The parser it adds must ``set_defaults(run=callable)``; ``run(args)`` returns the exit code.
_commands: dict[str, Callable[[argparse._SubParsersAction], argparse.ArgumentParser]] = {}


def command(name: str):
    """Decorator registering ``add_parser`` as the parser builder of subcommand ``name``.

    Parameters
    ----------
    name : str
        The subcommand, as typed on the command line.

    Returns
    -------
    callable
        The decorator; it returns the function unchanged.

    Raises
    ------
    ValueError
        If ``name`` is already registered.
    """
    def register(add_parser):
        if name in _commands:
            raise ValueError(f"command '{name}' is registered twice")
        _commands[name] = add_parser
        return add_parser

    return register


def exit_code(error: BaseException) -> int | None:
    """The exit code :data:`EXIT_CODES` gives ``error``, or None if it is not a handled error."""
    for cls in type(error).__mro__:
        if cls in EXIT_CODES:
            return EXIT_CODES[cls]
    return None


def error_message(error: BaseException) -> str:
    """One line describing a handled error (whitespace and newlines collapsed, over-long values cut)."""
    if isinstance(error, KeyboardInterrupt):
        text = "interrupted"
    elif isinstance(error, OSError) and not isinstance(error, GaitoptError) and error.strerror:
        where = error.filename if error.filename is not None else None
        text = f"{where}: {error.strerror}" if where is not None else error.strerror
    else:
        text = str(error) or type(error).__name__
    return shorten(text)


#: Seconds an interrupt may wait for Python to handle it before the process exits with 130 on its own.
INTERRUPT_GRACE = 1.0
_INTERRUPTED = threading.Event()
_CLAIM = threading.Lock()


def interrupted() -> bool:
    """Whether SIGINT arrived during this command (a solver may have swallowed the KeyboardInterrupt)."""
    return _INTERRUPTED.is_set()


def interrupt_message(command) -> str:
    if command == "sweep":
        return "interrupted; the points in flight are not written (rerun the same sweep to resume)"
    return "interrupted; nothing written"


_NATIVE = threading.Event()


@contextlib.contextmanager
def native_call():
    """A section (a whole solve: IPOPT and CasADi's evaluations) that an interrupt does not unwind: the
    handler only records it, and the watchdog prints the one-line message and exits 130 within
    INTERRUPT_GRACE. Raised inside CasADi, the KeyboardInterrupt would print CasADi's own warning."""
    _NATIVE.set()
    try:
        yield
    finally:
        _NATIVE.clear()
        if _INTERRUPTED.is_set():
            raise KeyboardInterrupt


class InterruptGuard:
    """SIGINT handling of a command run (main thread only; elsewhere a no-op).

    The handler records the interrupt (:func:`interrupted`) and raises
    KeyboardInterrupt as Python's does. A watchdog thread wakes on the signal
    (through :func:`signal.set_wakeup_fd`, which works while the main thread is in
    native code); if the interrupt is not handled within :data:`INTERRUPT_GRACE`
    seconds and no result folder is being written, it prints the one-line message
    and ends the process with exit code 130.
    """

    def __init__(self, message: str, sweep: bool = False):
        self.message, self.sweep = message, sweep
        self.done = threading.Event()
        self.active = False
        self.written = len(_committed())

    def final_message(self) -> str:
        """The message, or where the result went if this command wrote one before the interrupt."""
        done = _committed()[self.written:]
        if done and not self.sweep:
            return f"interrupted after the result was written to {done[-1]}"
        return self.message

    def __enter__(self):
        if threading.current_thread() is not threading.main_thread():
            return self
        _INTERRUPTED.clear()
        self.r, self.w = os.pipe()
        os.set_blocking(self.w, False)
        try:
            self.prev_fd = signal.set_wakeup_fd(self.w, warn_on_full_buffer=False)
            self.prev = signal.signal(signal.SIGINT, self._handler)
        except (ValueError, OSError):
            os.close(self.r)
            os.close(self.w)
            return self
        self.active = True
        threading.Thread(target=self._watch, name="gaitopt-interrupt", daemon=True).start()
        return self

    @staticmethod
    def _handler(signum, frame):
        _INTERRUPTED.set()
        if not _NATIVE.is_set():  # inside a solve the watchdog ends the process: CasADi sees no exception
            raise KeyboardInterrupt

    def _watch(self):
        from ..results.files import writes_in_progress

        while True:
            try:
                data = os.read(self.r, 64)
            except OSError:
                return
            if not data or self.done.is_set():
                return
            if signal.SIGINT not in data:
                continue
            _INTERRUPTED.set()
            while not self.done.wait(INTERRUPT_GRACE):
                if writes_in_progress():
                    continue
                if not _CLAIM.acquire(blocking=False):
                    return
                try:
                    os.write(2, f"{PROG}: error: {self.final_message()}\n".encode())
                finally:
                    os._exit(130)
            return

    def claim(self) -> bool:
        """Take the right to report the interrupt (False: the watchdog is reporting it and ends the process)."""
        self.claimed = _CLAIM.acquire(blocking=False)
        return self.claimed

    def __exit__(self, *exc):
        self.done.set()
        if getattr(self, "claimed", False):
            _CLAIM.release()
            self.claimed = False
        if self.active:
            signal.signal(signal.SIGINT, self.prev)
            signal.set_wakeup_fd(self.prev_fd)
            os.close(self.w)
            os.close(self.r)
        return False


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every registered subcommand."""
    from ..version import __version__  # the package constant: no read of the installed metadata per parser

    parser = argparse.ArgumentParser(
        prog=PROG,
        description="Gait programs and the optimal distribution of driving forces of walking machines "
                    "with three-joint legs.")
    parser.add_argument("--version", action="version", version=f"{PROG} {__version__}")
    parser.add_argument("--traceback", action="store_true",
                        help="show the full traceback of errors (for debugging)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for add_parser in _commands.values():
        add_parser(sub)
    return parser


def main(argv=None) -> int:
    """Run the command line.

    Parameters
    ----------
    argv : list of str, optional
        The arguments after the program name (default ``sys.argv[1:]``).

    Returns
    -------
    int
        The exit code: 0 on success, see :data:`EXIT_CODES` for errors, 2 for usage errors.
    """
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:  # usage error (2) or --help/--version (0): argparse has printed it
        return e.code if isinstance(e.code, int) else (0 if e.code is None else 2)
    if getattr(args, "run", None) is None:
        parser.print_usage(sys.stderr)
        print(f"{PROG}: error: a command is required (one of: {', '.join(_commands)})", file=sys.stderr)
        return 2
    guard = InterruptGuard(interrupt_message(args.command), sweep=args.command == "sweep")
    with guard, warnings.catch_warnings():
        # numpy's floating-point warnings are never the message: non-finite numbers are refused where they
        # would be written (one error line), and nothing else may reach stderr
        warnings.simplefilter("ignore", RuntimeWarning)
        try:
            code = args.run(args)
            sys.stdout.flush()
            if interrupted():  # a solver swallowed the KeyboardInterrupt
                raise KeyboardInterrupt
        except BrokenPipeError:  # e.g. `gaitopt check x.toml | head`: not an error of ours
            _silence_stdout()
            return 1
        except (Exception, KeyboardInterrupt) as e:
            if interrupted() or isinstance(e, KeyboardInterrupt):
                if args.traceback:
                    raise
                if not guard.claim():  # the watchdog is reporting it and ending the process
                    time.sleep(60)
                print(f"{PROG}: error: {guard.final_message()}", file=sys.stderr)
                return EXIT_CODES[KeyboardInterrupt]
            code = exit_code(e)
            if code is None or args.traceback:
                raise
            print(f"{PROG}: error: {error_message(e)}", file=sys.stderr)
            return code
    return 0 if code is None else int(code)


def _committed() -> list:
    """The result folders this process has written (none if the results layer is not loaded yet)."""
    files = sys.modules.get("gaitopt.results.files")
    return list(getattr(files, "COMMITTED", ())) if files is not None else []  # none while it is being imported


def _silence_stdout():
    """Point the stdout descriptor at /dev/null so that the interpreter's final flush cannot fail."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):
        pass


# --------------------------------------------------------------------------- helpers

def write_atomic(path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file in the same directory and ``os.replace``.

    The file gets the usual permissions (0666 less the umask); a failed write
    leaves ``path`` as it was.

    Raises
    ------
    GaitoptError
        If the file cannot be written, naming it.
    """
    path = Path(path)
    directory = path.parent if str(path.parent) else Path(".")
    try:
        fd, tmp = tempfile.mkstemp(dir=directory, prefix=f".{path.name}.", suffix=".part")
    except OSError as e:
        raise GaitoptError(f"cannot write the file ({e.strerror})", file=path) from None
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except OSError as e:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise GaitoptError(f"cannot write the file ({e.strerror})", file=path) from None


def console():
    """A rich console on the current stdout; wide when stdout is not a terminal so that nothing is cut."""
    from rich.console import Console

    tty = sys.stdout.isatty()
    return Console(file=sys.stdout, width=None if tty else 160, highlight=False, markup=False,
                   soft_wrap=False, color_system="auto" if tty else None)


def num(v, unit: str = "") -> str:
    if v is None:
        return "-"
    return f"{v:.6g}" + (f" {unit}" if unit else "")


def vec(v, digits: int = 4) -> str:
    v = [float(x) for x in v]
    tiny = 1e-12 * max([abs(x) for x in v] + [1.0])
    return "(" + ", ".join(f"{(0.0 if abs(x) < tiny else x):.{digits}g}" for x in v) + ")"


def derived_folder(result, what: str) -> Path:
    """``<RESULT_DIR>.<what>/``: the default place of what a command derives from a result folder (``export``,
    ``simulate``), beside it, so that the result folder itself (a committed one too) stays as it was written."""
    p = Path(os.path.normpath(result))
    if p.name in ("", ".", ".."):
        p = Path(os.path.abspath(result))
    return p.with_name(f"{p.name}.{what}")


def quantity(value, unit, fmt: str = ".4g") -> str:
    """``"0.365"`` or ``"10.8 N"``: a number with its unit, none for a ratio (no dangling space)."""
    return f"{value:{fmt}}" + (f" {unit}" if unit else "")


def passes_text(item) -> str:
    """How a failed dense-check item (:class:`gaitopt.results.checks.CheckItem`) passes its bound, for a
    one-line error; a pulling foot (friction usage infinite) by its normal force."""
    import math

    if not math.isfinite(item.value):
        return f"{item.name}: {item.note or 'infinite'} at t={item.time:.4g} s ({item.where})"
    return (f"{item.name} passes its bound by {quantity(item.excess, item.unit, '.3g')} at t={item.time:.4g} s "
            f"({item.where})")
