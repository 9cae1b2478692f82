"""What a sweep varies: ``--vary KEY=SPEC`` strings and grids of points.

- :func:`parse_spec`: ``start:stop:count`` (an inclusive range) or a comma list;
- :func:`parse_vary`: several ``--vary`` items into ``{key: values}``;
- :func:`make_points`: the Cartesian product, zipped ranges, or an explicit list of points.
"""
from __future__ import annotations

import builtins
import itertools
import json
import math

import numpy as np

from ..errors import ProblemFileError, SweepError
from ..optimize.keys import KEYS, MAX_SWEEP_POINTS, check_value
from ..optimize.problem import parse_value
from .folder import plain

__all__ = ["parse_spec", "parse_vary", "make_points"]


def parse_spec(key: str, spec: str) -> list:
    """The values of ``--vary KEY=SPEC``: ``start:stop:count`` (inclusive linspace) or a comma list.

    Raises
    ------
    SweepError
        Naming the key: empty spec, count not an integer >= 1 or above
        :data:`~gaitopt.optimize.keys.MAX_SWEEP_POINTS`, non-finite start/stop, a value the key table
        refuses (type, range), duplicate values.
    """
    spec = spec.strip()
    if not spec:
        raise SweepError("empty range: give start:stop:count or a comma list", key=key)
    if spec.count(":") == 2 and spec[0] not in "[{\"'":
        a, b, n = (_parse(key, s.strip()) for s in spec.split(":"))
        if isinstance(n, bool) or not isinstance(n, int):
            raise SweepError(f"count of {spec!r} must be an integer, got {n!r}", key=key)
        if n < 1:
            raise SweepError(f"empty range {spec!r}: count must be >= 1, got {n}", key=key)
        if n > MAX_SWEEP_POINTS:
            raise SweepError(f"range {_short(spec)} asks for {n} values; a sweep has at most {MAX_SWEEP_POINTS} "
                             "points", key=key)
        for name, v in (("start", a), ("stop", b)):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise SweepError(f"{name} of {spec!r} must be a finite number, got {v!r}", key=key)
            _check(key, v, f"{name} of {_short(spec)}")
        values = [float(f"{v:.12g}") for v in np.linspace(float(a), float(b), n)]
        if isinstance(a, int) and isinstance(b, int) and all(v == int(v) for v in values):
            values = [int(v) for v in values]
    elif ":" in spec and spec[0] not in "[{\"'":
        raise SweepError(f"range {_short(spec)} must be start:stop:count", key=key)
    else:
        parts = _split_top(spec)
        if len(parts) > MAX_SWEEP_POINTS:
            raise SweepError(f"the list has {len(parts)} values; a sweep has at most {MAX_SWEEP_POINTS} points",
                             key=key)
        values = [_parse(key, s.strip()) for s in parts]
        if any(isinstance(v, str) and not v for v in values):
            raise SweepError(f"empty value in the list {_short(spec)}", key=key)
    for v in values:
        _check(key, v, "value")
    texts = [json.dumps(v, sort_keys=True) for v in values]
    if len(set(texts)) != len(texts):
        raise SweepError(f"duplicate values in {_short(spec)}", key=key)
    return values


def _short(text: str) -> str:
    return repr(text) if len(text) <= 60 else repr(text[:57] + "...")


def _parse(key, text):
    try:
        return parse_value(text, key)
    except ProblemFileError as e:
        raise SweepError(e.reason, key=key) from None


def _check(key, value, what):
    """A swept value through the key table (:func:`gaitopt.optimize.keys.check_value`); other keys:
    numbers must be finite."""
    try:
        if key in KEYS:
            check_value(key, value, None)
        elif isinstance(value, float) and not math.isfinite(value):
            raise SweepError(f"{what} must be finite, got {value!r}", key=key)
    except ProblemFileError as e:
        raise SweepError(f"{what} {e.reason}", key=key) from None


def _split_top(text: str) -> list:
    """Split at commas outside brackets and quotes."""
    out, depth, quote, cur = [], 0, None, ""
    for c in text:
        if quote:
            quote = None if c == quote else quote
        elif c in "\"'":
            quote = c
        elif c in "[{":
            depth += 1
        elif c in "]}":
            depth -= 1
        elif c == "," and depth == 0:
            out.append(cur)
            cur = ""
            continue
        cur += c
    return out + [cur]


def parse_vary(items) -> dict:
    """``{key: values}`` of ``--vary KEY=SPEC`` strings (see :func:`parse_spec`), in the order given."""
    grid = {}
    for item in items:
        if "=" not in item:
            raise SweepError(f"--vary {item!r} must be KEY=SPEC (SPEC start:stop:count or a comma list)")
        key, spec = (s.strip() for s in item.split("=", 1))
        if not key:
            raise SweepError(f"--vary {item!r} has no key")
        if key in grid:
            raise SweepError("varied twice", key=key)
        grid[key] = parse_spec(key, spec)
    if not grid:
        raise SweepError("nothing to vary: give at least one --vary KEY=SPEC")
    return grid


def make_points(grid, zip: bool = False) -> tuple:
    """``(keys, points)``: the Cartesian product of ``grid`` ({key: values}), zipped ranges, or a list of dicts.

    Raises
    ------
    SweepError
        Empty grid or values, zipped ranges of different lengths, points with different keys, more
        than :data:`~gaitopt.optimize.keys.MAX_SWEEP_POINTS` points (checked before they are made).
    """
    if isinstance(grid, (list, tuple)):
        if len(grid) > MAX_SWEEP_POINTS:
            raise SweepError(f"the sweep has {len(grid)} points; the limit is {MAX_SWEEP_POINTS}")
        points = [dict(p) for p in grid]
        if not points or not all(isinstance(p, dict) and p for p in points):
            raise SweepError("an explicit sweep must be a non-empty list of non-empty {key: value} dicts")
        keys = tuple(points[0])
        if any(set(p) != set(keys) for p in points):
            raise SweepError(f"every explicit point must set the same keys ({', '.join(keys)})")
        return keys, [{k: plain(p[k]) for k in keys} for p in points]
    if not isinstance(grid, dict) or not grid:
        raise SweepError("the grid must be a non-empty {key: values} dict or a list of points")
    cols = {}
    for k, v in grid.items():
        v = parse_spec(k, v) if isinstance(v, str) else [plain(x) for x in np.atleast_1d(np.asarray(v, object))]
        if not v:
            raise SweepError("empty range: no values", key=k)
        cols[k] = v
    keys = tuple(cols)
    total = len(next(iter(cols.values()))) if zip else math.prod(len(v) for v in cols.values())
    if total > MAX_SWEEP_POINTS:
        sizes = " x ".join(str(len(v)) for v in cols.values())
        raise SweepError(f"the sweep has {total} points ({sizes}); the limit is {MAX_SWEEP_POINTS}")
    if zip:
        lengths = {k: len(v) for k, v in cols.items()}
        if len(set(lengths.values())) != 1:
            raise SweepError("--zip needs ranges of equal length, got "
                             + ", ".join(f"{k}: {n}" for k, n in lengths.items()))
        rows = list(builtins.zip(*cols.values()))
    else:
        rows = list(itertools.product(*cols.values()))
    return keys, [dict(builtins.zip(keys, r)) for r in rows]
