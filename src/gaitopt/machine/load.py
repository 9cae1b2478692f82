"""Read a machine from a file of any supported kind (:func:`load_machine`), and resolve the
``machine`` key of a problem file (:func:`resolve_machine`).

A problem file gives its machine either inline (a ``[machine]`` table) or as a
string: the path of a machine ``.toml`` or ``.urdf`` file, relative to the
problem file's folder unless absolute, or ``"example-robot-data:<path>"`` for
a URDF shipped with the example-robot-data package. A ``[machine]`` table may
also hold the keys that vary the machine it describes (or the machine file it
names with ``file``): a payload, segment and hip scales, limit scales
(:mod:`gaitopt.machine.variation`), applied after the machine is built. Both ``gaitopt check``,
``gaitopt export-urdf``, :func:`load_machine` and the problem reader use
:func:`resolve_machine`, so they accept the same files.
"""
from __future__ import annotations

from pathlib import Path

import os

from ..errors import GaitoptError, ProblemFileError, URDFError
from .checks import check_machine_ranges, file_kind
from .toml_io import MACHINE_TABLE_KEYS, machine_from_table, read_toml_document
from .urdf import load_urdf
from .variation import VARIATION_KEYS, apply_variation, parse_variation, split_variation

__all__ = ["load_machine", "resolve_machine", "machine_path"]

#: Prefix of a machine string naming a URDF inside the example-robot-data package.
ROBOT_DATA = "example-robot-data:"


def machine_path(value: str, file=None) -> Path:
    """The file a machine string of a problem file names.

    Parameters
    ----------
    value : str
        ``"path/to/machine.toml"``, ``"robot.urdf"`` (relative to the folder of
        ``file`` unless absolute) or ``"example-robot-data:<package path>"``.
    file : str or Path, optional
        The problem file holding the string (None: relative to the working folder).

    Returns
    -------
    Path

    Raises
    ------
    ProblemFileError
        An example-robot-data path that the installed package does not hold.
    """
    if value.startswith(ROBOT_DATA):
        from .urdf import example_robot_data_path

        try:
            return Path(example_robot_data_path(value))
        except URDFError as e:  # from a problem file: its key; given directly (a command line): the name itself
            raise ProblemFileError(e.reason, file=file if file is not None else value,
                                   key="machine" if file is not None else None) from None
    p = Path(value).expanduser()
    if not p.is_absolute() and file is not None:
        p = Path(file).parent / p
    return p


def resolve_machine(value, file=None, *, _depth: int = 0):
    """The machine of a problem file's ``machine`` key.

    Parameters
    ----------
    value : str or dict
        A ``[machine]`` table, or a string naming a machine file (see
        :func:`machine_path`). A table may hold the keys of
        :mod:`gaitopt.machine.variation` (``payload``, ``scale``, ``hip_scale``,
        ``effort_scale``, ``velocity_scale``) beside the machine, or beside
        ``file``, a machine file's name (as the string form).
    file : str or Path, optional
        The problem file: named in errors, and the folder relative paths start from.

    Returns
    -------
    Machine

    Raises
    ------
    ProblemFileError
        Naming ``file`` and the key ``machine``. A relative path that does not
        exist is reported with the place it was resolved to and how to fix it.
    URDFError, ModelError
        From the machine file itself.
    """
    where = file if file is not None else "<problem>"
    if isinstance(value, dict):
        unknown = [k for k in value if k not in MACHINE_TABLE_KEYS + VARIATION_KEYS]
        if unknown:
            raise ProblemFileError(f"unknown key(s) {', '.join(map(repr, unknown))}; allowed: "
                                   f"{', '.join(MACHINE_TABLE_KEYS + VARIATION_KEYS)}", file=where, key="machine")
        base, var = split_variation(value)
        if "file" in value:
            others = [k for k in value if k not in VARIATION_KEYS]
            if others:
                raise ProblemFileError(f"'{others[0]}' cannot be given with 'file' (the machine file gives the "
                                       "machine; beside it only the keys that vary it: "
                                       f"{', '.join(k for k in VARIATION_KEYS if k != 'file')})",
                                       file=where, key=f"machine.{others[0]}")
            if not isinstance(base, str) or not base:
                raise ProblemFileError(f"must be a machine file name, got {base!r}", file=where, key="machine.file")
        variation = parse_variation(var, where, "machine")  # shapes and ranges first, before any file is read
        if isinstance(base, str):
            machine = resolve_machine(base, file, _depth=_depth)
        else:
            machine = machine_from_table(base, where)
        machine = apply_variation(machine, variation, file=where, key_prefix="machine")
        check_machine_ranges(machine, where, "machine")
        return machine
    if not isinstance(value, str):
        raise ProblemFileError(f"must be a [machine] table or a file name, got {type(value).__name__}",
                               file=file, key="machine")
    path = machine_path(value, file)
    if not path.exists() and not value.startswith(ROBOT_DATA):
        relative = not Path(value).expanduser().is_absolute() and file is not None
        how = (f"resolved relative to the problem file's folder as {path}, which does not exist; copy the "
               "machine file there, or give an absolute path or 'example-robot-data:<path>'"
               if relative else f"{path} does not exist")
        raise ProblemFileError(f"machine file {value!r} not found: {how}", file=file, key="machine")
    if _depth > 4:
        raise ProblemFileError(f"machine file {value!r} refers to further machine files more than 4 deep",
                               file=file, key="machine")
    try:
        return load_machine(path, _depth=_depth + 1)
    except GaitoptError as e:
        raise ProblemFileError(str(e), file=file, key="machine") from None


def load_machine(path, *, _depth: int = 0, **kw):
    """Read a machine from a file, by extension.

    Parameters
    ----------
    path : str or Path
        A ``.urdf`` file (read by :func:`load_urdf`; ``"example-robot-data:<path>"``
        names one of that package), or a ``.toml`` machine or
        problem file whose ``machine`` key is a ``[machine]`` table or names a
        machine file (see :func:`resolve_machine`).
    **kw
        For ``.urdf`` only: ``feet`` and ``base`` of :func:`load_urdf`.

    Returns
    -------
    Machine

    Raises
    ------
    ProblemFileError
        Missing file, a directory, FIFO, socket or device instead of a regular file (refused at once,
        saying which), unknown extension, malformed or invalid TOML.
    URDFError
        An invalid URDF.
    """
    if str(path).startswith(ROBOT_DATA):
        path = machine_path(str(path))
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".urdf", ".toml"):
        raise ProblemFileError(f"unknown machine file type '{path.suffix}' (expected .urdf or .toml)", file=path)
    _check_regular(path, ProblemFileError)
    if suffix == ".urdf":
        return load_urdf(path, **kw)
    if kw:
        raise TypeError(f"load_machine: options {sorted(kw)} apply to URDF files only")
    doc = read_toml_document(path)
    if "machine" not in doc:
        raise ProblemFileError(f"no [machine] table (top-level keys: {', '.join(doc) or 'none'})", file=path)
    return resolve_machine(doc["machine"], path, _depth=_depth)


def _check_regular(path: Path, error) -> None:
    """Refuse at once a path that is missing or not a regular file, saying what it is."""
    if "\0" in str(path):
        raise error("a file name cannot hold a NUL character", file=repr(str(path)))
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        raise error("broken symbolic link" if os.path.islink(path) else "file not found", file=path) from None
    except OSError as e:
        raise error(f"cannot read the file ({e.strerror})", file=path) from None
    kind = file_kind(mode)
    if kind is not None:
        link = f" (a link to {os.path.realpath(path)})" if os.path.islink(path) else ""
        raise error(f"is {kind}{link}, not a regular file", file=path)
