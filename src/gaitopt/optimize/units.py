"""Units of the NLP and their derivative functions, generated once per unit and kept (compiled) on disk.

A *unit* is a small symbolic function of a few variables ``w`` and parameters ``p`` that the NLP evaluates at
many instances (every evaluation point of a stance set, every shooting interval, ...): its objective part
``f``, its constraint rows ``g`` and, for a Gauss-Newton Hessian, a residual ``r`` whose sum of squares is the
part of ``f`` that the Gauss-Newton form approximates. A :class:`UnitSpec` says what shapes a unit (cheap,
hashable, no symbolic work); :meth:`UnitSpec.build` makes its :class:`Symbolic` expressions.

From a unit, :class:`Unit` generates (once) the functions the NLP needs, each a ``casadi.Function``:

=============  ==============================  ==================================================
name           inputs -> outputs               what
=============  ==============================  ==================================================
``val``        (w, p) -> (F, g)                the objective ``F = f + f_res`` and the rows
``der``        (w, p) -> (F, g, dF, Jg, Jr)    with the gradient of F and the Jacobians of g, r
``hess``       (w, p, sigma, lam) -> H         ``triu`` of the exact Hessian of ``sigma F + lam' g``
``hess_gn``    (w, p, sigma, lam) -> H         ``triu`` of ``sigma d2 f + (lam o c)' d2 g``: the
                                               curvature the Gauss-Newton form keeps (``c``: the
                                               rows whose kind keeps it); the assembler adds
                                               ``2 sigma Jr' Jr``
``out``        (w, p) -> outputs               what a result reads (GDF, reactions, ...)
=============  ==============================  ==================================================

Each is compiled with the system C compiler and cached on disk (:mod:`gaitopt.mechanics.codegen`), keyed by
the unit's spec, the function, the gaitopt modules it is generated from (:func:`source_closure`: not the
results, the solver or the command line), CasADi's version and the compiler: a second build of the same
structure loads them (:func:`compile_policy` says what happens on a miss). ``out`` is interpreted
(it runs once per solve).
"""
from __future__ import annotations

import hashlib
import os
import re
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from ..errors import GaitoptError
from ..mechanics import codegen

if TYPE_CHECKING:  # annotations only
    from .blocks.base import Fields

__all__ = ["Symbolic", "UnitSpec", "Unit", "Mapped", "FUNCTIONS", "compile_policy", "unit_for", "clear_memory"]

#: The derivative functions of a unit (see the module docstring).
FUNCTIONS = ("val", "der", "hess", "hess_gn")
#: Functions of more operations are not compiled (interpreted only): at -O1 gcc takes minutes and gigabytes for
#: them (the exact Hessian of a tripod's point, 634,000 operations: 3 min, 1 GB), longer than they would save.
MAX_COMPILE_OPS = 1_000_000
#: What happens when a unit's compiled function is not in the disk cache (``GAITOPT_COMPILE``):
#: "background" (default): the solve runs the interpreted function and the compilation runs in a background
#: process for the next run; "wait": compile first, then solve; "off": interpreted only, nothing compiled.
POLICIES = ("background", "wait", "off")


def compile_policy() -> str:
    """The compile policy of this process: ``GAITOPT_COMPILE`` (see :data:`POLICIES`), default "background"."""
    v = os.environ.get("GAITOPT_COMPILE", "background").strip().lower() or "background"
    if v not in POLICIES:
        raise GaitoptError(f"GAITOPT_COMPILE must be one of {', '.join(POLICIES)}, got {v!r}")
    return v


@dataclass
class Symbolic:
    """The expressions of one unit.

    Attributes
    ----------
    w, p : SX (nw,), (np,)
        Variables and parameters.
    g : SX (ng,)
        Constraint rows.
    f : SX scalar
        The objective part every Hessian keeps exactly (e.g. a quadratic cost term).
    f_res : SX scalar
        The objective part the Gauss-Newton Hessian replaces by ``2 Jr' Jr`` (``f_res = sumsqr(r)``).
    r : SX (nr,)
        The residual of ``f_res`` (empty when ``f_res`` is 0).
    curvature : (ng,) bool
        The rows whose exact curvature the Gauss-Newton Hessian keeps.
    outputs : dict
        Named expressions a result reads (dense).
    """

    w: ca.SX
    p: ca.SX
    g: ca.SX
    f: ca.SX = field(default_factory=lambda: ca.SX(0))
    f_res: ca.SX = field(default_factory=lambda: ca.SX(0))
    r: ca.SX = field(default_factory=lambda: ca.SX(0, 1))
    curvature: np.ndarray | None = None
    outputs: dict = field(default_factory=dict)


class UnitSpec:
    """What shapes one unit. Subclasses are frozen dataclasses; they give

    - ``family``: a short name (``"point"``, ``"continuity"``, ...);
    - :meth:`sizes`: ``(nw, np, ng)`` without building anything;
    - :meth:`rows`: the row templates of g (:func:`gaitopt.optimize.rows.templates`);
    - :meth:`build`: the :class:`Symbolic` unit;
    - :meth:`identity`: a text naming everything that shapes the unit (its cache key).
    """

    family = "unit"

    def sizes(self) -> tuple:
        raise NotImplementedError

    def var_fields(self) -> Fields:
        """The named fields of the unit's variables w (a block's specs give them)."""
        raise NotImplementedError

    def param_fields(self) -> Fields:
        """The named fields of the unit's parameters p."""
        raise NotImplementedError

    def rows(self) -> dict:
        raise NotImplementedError

    def build(self) -> Symbolic:
        raise NotImplementedError

    def identity(self) -> str:
        return repr(self)


def source_closure(root: str, modules) -> list:
    """The source files of ``modules`` (dotted names under the package folder ``root``) and of every module of
    the package they import, directly or not (read from the files: a static closure of their ``import``
    statements, inside functions too, the enclosing packages' ``__init__.py`` included), sorted."""
    seen: dict = {}  # module name -> its file
    todo = list(modules)
    while todo:
        name = todo.pop()
        path = None if name in seen else _module_file(root, name)
        if path is None:
            continue
        seen[name] = path
        parts = name.split(".")
        todo += [".".join(parts[:i]) for i in range(2, len(parts))]  # the enclosing packages
        todo += _imports(root, name, path)
    return sorted(seen.values())


#: An import statement: ``from X import names`` (a parenthesised list may span lines) or ``import X, Y``.
_IMPORT = re.compile(r"^[ \t]*(?:from[ \t]+([.\w]+)[ \t]+import[ \t]+(\([^)]*\)|[^\n#;]*)|import[ \t]+([^\n#;]+))",
                     re.MULTILINE)


def _imports(root: str, name: str, path: str) -> list:
    """The dotted names of the package's modules (and of names inside them) that the module ``name`` imports,
    read from its text (a line of a docstring that reads as an import counts too: the closure can only grow),
    kept per file version."""
    st = os.stat(path)
    key = (path, st.st_mtime_ns, st.st_size)
    if key not in _IMPORTS:
        package = os.path.basename(root)
        with open(path, encoding="utf-8") as fh:
            text = fh.read().replace("\\\n", " ")
        here = name if path.endswith("__init__.py") else name.rsplit(".", 1)[0]
        out: list = []
        for m in _IMPORT.finditer(text):
            if m.group(3) is not None:  # import a.b, c as d
                out += [n.split()[0] for n in m.group(3).split(",") if n.strip().startswith(package)]
                continue
            base, names = m.group(1), m.group(2).strip("() \t\n").replace("\n", " ")
            level = len(base) - len(base.lstrip("."))
            if level:
                up = here.split(".")[:len(here.split(".")) - level + 1]
                base = ".".join(up + ([base[level:]] if base[level:] else []))
            if base.split(".")[0] == package:
                out += [base] + [f"{base}.{n.split()[0]}" for n in names.split(",") if n.strip()]
        _IMPORTS[key] = out
    return _IMPORTS[key]


_IMPORTS: dict = {}


def _module_file(root: str, name: str) -> str | None:
    """The file of the module ``name`` (``package.a.b``) under ``root``, or None (not a module: a name inside one)."""
    rel = os.path.join(root, *name.split(".")[1:])
    for path in (rel + ".py", os.path.join(rel, "__init__.py")):
        if os.path.isfile(path):
            return path
    return None


def _source_hash(spec_module: str, root: str | None = None) -> str:
    """A hash of the gaitopt source a unit is generated from (this module, the module of its spec, and what they
    import: :func:`source_closure`; ``root``: the package folder, default this one): a compiled unit of another
    version of that code is never reused, and an edit elsewhere (results, the solver, the command line) keeps
    the cache."""
    root = root or os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    if (root, spec_module) not in _SOURCE:
        h = hashlib.sha256()
        for path in source_closure(root, (__name__, spec_module)):
            h.update(os.path.relpath(path, root).encode())
            with open(path, "rb") as fh:
                h.update(fh.read())
        _SOURCE[(root, spec_module)] = h.hexdigest()
    return _SOURCE[(root, spec_module)]


_SOURCE: dict = {}


class Unit:
    """A unit's functions, generated on first use; compiled ones are loaded from the disk cache.

    Parameters
    ----------
    spec : UnitSpec
    """

    def __init__(self, spec: UnitSpec):
        self.spec = spec
        ident = "\n".join([spec.identity(), _source_hash(type(spec).__module__), ca.__version__])  # type: ignore[attr-defined]  # not in casadi's stubs
        self.key = hashlib.sha256(ident.encode()).hexdigest()[:24]
        self.nw, self.np, self.ng = spec.sizes()
        self._sym: Symbolic | None = None
        self._fn: dict = {}
        self.compiled: dict = {}  # name -> bool: whether the function in use is compiled C
        self.events: list = []  # (name, what) for the progress line: "loaded", "compiling", "compiled", "notice: ..."

    # -- symbolic ------------------------------------------------------------------------------------------------
    def symbolic(self) -> Symbolic:
        if self._sym is None:
            sym = self.spec.build()
            if sym.curvature is None:
                sym.curvature = np.zeros(sym.g.shape[0], bool)
            if (sym.w.shape[0], sym.p.shape[0], sym.g.shape[0]) != (self.nw, self.np, self.ng):
                raise AssertionError(f"unit {self.spec.family}: sizes {sym.w.shape[0], sym.p.shape[0], sym.g.shape[0]} "
                                     f"differ from its spec's {self.nw, self.np, self.ng}")
            self._sym = sym
        return self._sym

    def _name(self, fn: str) -> str:
        return f"u{self.key}_{fn}"

    def _build(self, fn: str) -> ca.Function:
        s = self.symbolic()
        F = s.f + s.f_res
        name = self._name(fn)
        if fn == "val":
            return ca.Function(name, [s.w, s.p], [F, s.g], ["w", "p"], ["F", "g"])
        if fn == "der":
            ng, nr = s.g.shape[0], s.r.shape[0]
            J = ca.jacobian(ca.vertcat(F, s.g, s.r), s.w)
            return ca.Function(name, [s.w, s.p], [F, s.g, ca.densify(J[0, :].T), J[1:1 + ng, :], J[1 + ng:1 + ng + nr, :]],
                               ["w", "p"], ["F", "g", "dF", "Jg", "Jr"])
        sig, lam = ca.SX.sym("sigma"), ca.SX.sym("lam", s.g.shape[0])
        if fn == "hess":
            H = ca.hessian(sig * F + ca.dot(lam, s.g), s.w)[0]
        elif fn == "hess_gn":
            c = ca.DM(np.asarray(s.curvature, dtype=float))
            H = ca.hessian(sig * s.f + ca.dot(lam * c, s.g), s.w)[0]
        elif fn == "out":
            names = list(s.outputs)
            return ca.Function(name, [s.w, s.p], [ca.densify(s.outputs[k]) for k in names], ["w", "p"], names)
        else:
            raise ValueError(fn)
        return ca.Function(name, [s.w, s.p, sig, lam], [ca.triu(H)], ["w", "p", "sigma", "lam"], ["H"])

    def describe(self) -> str:
        """E.g. ``"point RF, LM, RH (between nodes)"``, ``"continuity"``."""
        return self.spec.describe() if hasattr(self.spec, "describe") else self.spec.family

    def function(self, fn: str, policy: str | None = None, notify=None) -> ca.Function:
        """The function ``fn`` (see :data:`FUNCTIONS`, and ``"out"``): compiled from the disk cache if there, else
        by ``policy`` (default :func:`compile_policy`): interpreted now and compiled in the background for the
        next run, compiled now, or interpreted only. ``notify(text)`` hears of a compilation that waits."""
        f = self._fn.get(fn)
        if f is not None:
            return f
        policy = compile_policy() if policy is None else policy
        if fn == "out" or policy == "off" or not codegen.compiler_available():
            if fn != "out" and policy != "off" and "no compiler" not in {e[1] for e in self.events}:
                self.events.append((fn, "no compiler"))
            f, done = self._build(fn), False
        else:
            name = self._name(fn)
            f, notice = codegen.load_cached(name)
            if notice:
                self.events.append((fn, "notice: " + notice))
            done = f is not None
            if f is None:
                built = self._build(fn)
                if built.n_instructions() > MAX_COMPILE_OPS:
                    self.events.append((fn, f"interpreted ({built.n_instructions()} operations: too large to compile)"))
                    self._fn[fn], self.compiled[fn] = built, False
                    return built
                if policy == "wait":
                    import time

                    if notify is not None:
                        notify(f"compiling {self.describe()}: {fn} ({built.n_instructions()} operations) ...")
                    t0 = time.perf_counter()
                    f, done = codegen.compile_cached(built, name), True
                    self.events.append((fn, f"compiled in {time.perf_counter() - t0:.1f} s"))
                else:
                    if codegen.compile_in_background(built, name):
                        self.events.append((fn, "compiling in the background"))
                    f = built
            else:
                self.events.append((fn, "loaded"))
        self._fn[fn] = f
        self.compiled[fn] = done
        return f


_UNITS: dict = {}


def unit_for(spec: UnitSpec) -> Unit:
    """The process's :class:`Unit` of ``spec`` (one per distinct spec: its functions are generated once)."""
    u = _UNITS.get(spec)
    if u is None:
        u = _UNITS[spec] = Unit(spec)
    return u


def clear_memory() -> None:
    """Forget the units held in memory (the disk cache stays)."""
    _UNITS.clear()


class Mapped:
    """A unit function evaluated at ``m`` instances in place, through ``casadi.Function.buffer`` on numpy memory.

    ``ins[i]`` (m, nnz_in(i)) and ``outs[i]`` (m, nnz_out(i)) are C-ordered arrays: the mapped function's
    column-major inputs and outputs (each instance's nonzeros contiguous). Inputs shared by all instances
    (``shared``) are (nnz_in(i),).
    """

    def __init__(self, f: ca.Function, m: int, shared=()):
        self.f, self.m = f, int(m)
        fm = f.map(f"{f.name()}_map{m}", "serial", self.m, list(shared), [])
        self.ins = [np.zeros(f.nnz_in(i)) if i in shared else np.zeros((self.m, f.nnz_in(i))) for i in range(f.n_in())]
        self.outs = [np.zeros((self.m, f.nnz_out(i))) for i in range(f.n_out())]
        self._buf, self._eval = fm.buffer()
        for i, a in enumerate(self.ins):
            # casadi's stubs ask for a size and a Buffer; the binding takes the length of any memoryview
            self._buf.set_arg(i, memoryview(a.reshape(-1)))  # type: ignore[call-arg, arg-type]
        for i, o in enumerate(self.outs):
            self._buf.set_res(i, memoryview(o.reshape(-1)))  # type: ignore[call-arg, arg-type]

    def __call__(self):
        self._eval()
        return self.outs
