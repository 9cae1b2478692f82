"""The optimal distribution for any number m = 0..N of stance legs, with the motion conditions.

The paper's elimination (Statements 3-6, eqs. (6)-(12)) takes three support
legs; :func:`gaitopt.mechanics.distribution.kkt_function` extends it to any
m >= 3. This module generalises it to every m. With m stance point feet at
``p_j`` the reactions enter the six body equations (1)-(2) through the wrench
map ``G = [G_1 ... G_m]`` (6 x 3m), ``G_j = [I; [p_j]x]``::

    G F = w,    w = [E_01; E_11]                           (1)-(2)

``rank G`` is 6 for three or more non-collinear feet, 5 for two feet, 3 for one
and 0 in flight. The part of ``w`` outside ``range G`` cannot come from the
ground; it gives ``6 - rank G`` *motion conditions* on the body motion, whose
residuals the functions return as ``conditions``:

- two feet a, b (legs in machine order, ``n = (p_b - p_a) / |p_b - p_a|``): the
  moment about the line through the feet vanishes,
  ``c = n . (E_11 - p_a x E_01) = 0`` [N m] (1 condition);
- one foot p: the moment about the foot vanishes, ``c = E_11 - p x E_01 = 0``
  [N m] (3 conditions);
- flight: ``c = [E_01; E_11] = 0`` [N; N m] (6 conditions), the momentum
  evolves under gravity (and the external wrench) alone.

The unproducible part of ``w`` is the couple ``(0, c n)`` (two feet), ``(0, c)``
(one foot) or ``w`` itself (flight): with moments taken about a stance foot it
is the orthogonal projection of ``w`` onto the complement of ``range G``, and it
does not depend on the world origin. The reactions produce the rest,
``G F = w - unproducible``, which fixes them up to ``3m - rank G`` free
components, chosen to minimise the paper's criterion
``J = sum_stance sum_i k_ji Q_ji^2`` with ``Q_j = H_j - E_j^T F_j`` (3): the
KKT form restricted to ``range G``.

- m >= 3 (``"multi"``): today's KKT form (no condition), identical expressions.
- m = 2 (``"pair"``): ``F_b = F_b0 + s n``, ``F_a = E_01 - F_b``,
  ``F_b0 = (E_11 - p_a x E_01) x r / |r|^2`` (``r = p_b - p_a``): one free
  component, the squeeze ``s`` along the line between the feet; with
  ``Q_a = Q_a0 + s u_a``, ``Q_b = Q_b0 - s u_b``, ``u = E^T n``, the optimum is
  ``s = (sum k_b Q_b0 u_b - sum k_a Q_a0 u_a) / (sum k_a u_a^2 + sum k_b u_b^2)``.
- m = 1 (``"single"``): ``F = E_01``, no free component.
- m = 0 (``"flight"``): ``F = 0``, every GDF is its ``H`` (4), J = 0.

Every builder is a pure function of a frozen :class:`~gaitopt.machine.model.Machine`
and returns a named ``casadi.Function`` with the inputs of ``kkt_function``,
``(x, stance, k, f_ext, m_ext)``, and the outputs ``(gdf, reactions, cost,
conditions, d_norm, foot)``. The stance is a numeric 0/1 mask (one Function
serves every stance set of its class): the feet are selected by polynomials of
the mask, smooth and without branching. A mask of another count gives
meaningless numbers; :func:`stance_class` tells the class of a count.
"""
from __future__ import annotations

import casadi as ca

from .distribution import kkt_expressions
from .dynamics import dynamics_expressions, state_symbols
from ..machine.model import Machine

#: Stance classes by stance count: 0 "flight", 1 "single", 2 "pair", 3 or more "multi".
CLASSES = ("flight", "single", "pair", "multi")
#: Number of motion conditions of each class.
CONDITION_SIZE = {"flight": 6, "single": 3, "pair": 1, "multi": 0}
#: What each condition is, and its unit.
CONDITION_LABELS = {
    "flight": tuple(f"{a} component of the net force E_01" for a in "xyz") +
              tuple(f"{a} component of the moment E_11 about the world origin" for a in "xyz"),
    "single": tuple(f"{a} component of the moment about the foot" for a in "xyz"),
    "pair": ("moment about the line through the feet",),
    "multi": (),
}
CONDITION_UNITS = {"flight": ("N", "N", "N", "N m", "N m", "N m"), "single": ("N m",) * 3,
                   "pair": ("N m",), "multi": ()}
#: Output names of every general function.
OUTPUTS = ("gdf", "reactions", "cost", "conditions", "d_norm", "foot")
INPUTS = ("x", "stance", "k", "f_ext", "m_ext")


def condition_scale(machine: Machine, cls, length: float):
    """Natural scale of each motion condition of class ``cls``: ``M |g|`` [N] for a force, ``M |g| L``
    [N m] for a moment (M the machine's mass, ``length`` L [m] a size of the support, e.g. the largest
    distance of a foot from the body). Returns a tuple of ``CONDITION_SIZE[cls]`` floats, for scaling
    the conditions as constraints or judging their residuals."""
    if not isinstance(cls, str):
        cls = stance_class(cls)
    w = machine.total_mass * float(sum(g * g for g in machine.gravity_array) ** 0.5)
    return tuple(w if u == "N" else w * float(length) for u in CONDITION_UNITS[cls])


def motion_condition_length(machine: Machine) -> float:
    """L [m] of the moment scale ``M |g| L`` of the motion conditions: the largest distance of a leg's first
    joint from the body origin plus the leg's reach (its link offsets and foot point), at least 0.01 m.
    A property of the machine alone, so constraints and checks scale alike at every instant."""
    best = 0.01
    for leg in machine.legs:
        offs = [sum(c * c for c in j.origin_xyz) ** 0.5 for j in leg.joints]
        reach = sum(offs[1:]) + sum(c * c for c in leg.foot) ** 0.5
        best = max(best, offs[0] + reach)
    return float(best)


def stance_class(n_stance: int) -> str:
    """The class of a stance count: "flight" (0), "single" (1), "pair" (2) or "multi" (3 or more)."""
    n = int(n_stance)
    if n < 0:
        raise ValueError(f"a stance count is >= 0, got {n}")
    return CLASSES[min(n, 3)]


def _select(M, sel):
    """``sum_j sel_j M_j`` over the column blocks M_j of ``M`` (block width ``M.size2() / N``)."""
    n = sel.numel()
    w = M.size2() // n
    out = ca.SX.zeros(M.size1(), w)
    for j in range(n):
        out += sel[j] * M[:, w * j:w * (j + 1)]
    return out


def pair_selections(stance):
    """``(sel_a, sel_b)``: one-hot (N,) masks of the first and second stance legs of a two-leg mask.

    With ``c_j = stance_1 + ... + stance_j``: ``sel_a = stance (2 - c)``, ``sel_b = stance (c - 1)``,
    polynomials exact for a 0/1 mask with two ones.
    """
    n = stance.numel()
    c, cum = [], 0
    for j in range(n):
        cum = cum + stance[j]
        c.append(cum)
    c = ca.vertcat(*c)
    return stance * (2 - c), stance * (c - 1)


def _spread(ex, sel, Qsel, Fsel, gdf, F):
    """Add a stance leg's GDF ``Qsel`` and reaction ``Fsel`` into the (3, N) ``gdf`` and ``F`` at ``sel``."""
    Hsel = _select(ex["H"], sel)
    return gdf + ca.mtimes(Qsel - Hsel, sel.T), F + ca.mtimes(Fsel, sel.T)


def pair_expressions(machine: Machine, ex: dict, stance, k) -> dict:
    """Two stance legs: the optimum under one motion condition (moment about the line of the feet)."""
    sa, sb = pair_selections(stance)
    pa, pb = _select(ex["foot"], sa), _select(ex["foot"], sb)
    Ea, Eb = _select(ex["e"], sa), _select(ex["e"], sb)
    Ha, Hb = _select(ex["H"], sa), _select(ex["H"], sb)
    ka, kb = _select(k, sa), _select(k, sb)
    E01, E11 = ex["E01"], ex["E11"]
    r = pb - pa
    rr = ca.dot(r, r)
    n = r / ca.sqrt(rr)
    Ma = E11 - ca.cross(pa, E01)  # moment about foot a
    cond = ca.dot(n, Ma)
    Fb0 = ca.cross(Ma, r) / rr  # r x Fb0 = Ma - (n . Ma) n
    Fa0 = E01 - Fb0
    Qa0 = Ha - ca.mtimes(Ea.T, Fa0)
    Qb0 = Hb - ca.mtimes(Eb.T, Fb0)
    ua, ub = ca.mtimes(Ea.T, n), ca.mtimes(Eb.T, n)
    s = (ca.dot(kb * Qb0, ub) - ca.dot(ka * Qa0, ua)) / (ca.dot(ka * ua, ua) + ca.dot(kb * ub, ub))
    Fa, Fb = Fa0 - s * n, Fb0 + s * n
    Qa, Qb = Qa0 + s * ua, Qb0 - s * ub
    cost = ca.dot(ka, Qa * Qa) + ca.dot(kb, Qb * Qb)
    gdf, F = _spread(ex, sa, Qa, Fa, ex["H"], ca.SX.zeros(3, machine.n_legs))
    gdf, F = _spread(ex, sb, Qb, Fb, gdf, F)
    return {"gdf": gdf, "reactions": F, "cost": cost, "conditions": cond, "squeeze": s}


def single_expressions(machine: Machine, ex: dict, stance, k) -> dict:
    """One stance leg: ``F = E_01``; three motion conditions (moment about the foot)."""
    p = _select(ex["foot"], stance)
    E, H, kk = _select(ex["e"], stance), _select(ex["H"], stance), _select(k, stance)
    E01, E11 = ex["E01"], ex["E11"]
    Q = H - ca.mtimes(E.T, E01)
    gdf, F = _spread(ex, stance, Q, E01, ex["H"], ca.SX.zeros(3, machine.n_legs))
    return {"gdf": gdf, "reactions": F, "cost": ca.dot(kk, Q * Q), "conditions": E11 - ca.cross(p, E01)}


def flight_expressions(machine: Machine, ex: dict, stance, k) -> dict:
    """No stance leg: no reaction, ``Q = H``, J = 0; six motion conditions ``E_01 = 0``, ``E_11 = 0``."""
    return {"gdf": ex["H"], "reactions": ca.SX.zeros(3, machine.n_legs), "cost": ca.SX(0),
            "conditions": ca.vertcat(ex["E01"], ex["E11"])}


def multi_expressions(machine: Machine, ex: dict, stance, k) -> dict:
    """Three or more stance legs: the KKT form of ``kkt_expressions`` (no motion condition)."""
    out = dict(kkt_expressions(machine, ex, stance, k))
    out["conditions"] = ca.SX(0, 1)
    return out


_EXPRESSIONS = {"flight": flight_expressions, "single": single_expressions, "pair": pair_expressions,
                "multi": multi_expressions}


def general_expressions(machine: Machine, ex: dict, stance, k, cls: str) -> dict:
    """Symbolic distribution of class ``cls`` for dynamics expressions ``ex`` (from ``dynamics_expressions``).

    ``stance`` (N,) 0/1 mask, ``k`` (3, N) weights. Returns ``gdf`` (3, N), ``reactions`` (3, N), ``cost``
    and ``conditions`` (``CONDITION_SIZE[cls]``,), for embedding in a larger expression graph.
    """
    if cls not in _EXPRESSIONS:
        raise ValueError(f"stance class must be one of {', '.join(CLASSES)}, got {cls!r}")
    return _EXPRESSIONS[cls](machine, ex, stance, k)


def general_function(machine: Machine, cls) -> ca.Function:
    """Named ``casadi.Function`` ``"distribution_<cls>"`` for one stance class.

    Parameters
    ----------
    machine : Machine
    cls : {"flight", "single", "pair", "multi"} or int
        A class, or a stance count (see :func:`stance_class`).

    Returns
    -------
    casadi.Function
        Inputs ``x`` (24 + 9N) state, ``stance`` (N) 0/1 mask holding the class's count of ones (any
        count of at least 3 for "multi"; ignored in flight), ``k`` (3, N) weights, ``f_ext`` and ``m_ext``
        (3) the external force [N] and moment about the world origin [N m] on the body. Outputs ``gdf``
        (3, N) [N or N m], ``reactions`` (3, N) world-frame ground forces [N] (zero for swing legs),
        ``cost`` J, ``conditions`` (``CONDITION_SIZE[cls]``, 1) the motion-condition residuals
        (see the module docstring; zero when the body motion can be supported), ``d_norm`` (1, N)
        and ``foot`` (3, N) for the caller's singularity checks. For "multi" it equals
        ``kkt_function``'s result.
    """
    if not isinstance(cls, str):
        cls = stance_class(cls)
    x, f, m = state_symbols(machine)
    stance = ca.SX.sym("stance", machine.n_legs)
    k = ca.SX.sym("k", 3, machine.n_legs)
    ex = dynamics_expressions(machine, x, f, m)
    out = general_expressions(machine, ex, stance, k, cls)
    return ca.Function(f"distribution_{cls}", [x, stance, k, f, m],
                       [out["gdf"], out["reactions"], out["cost"], out["conditions"], ex["d_norm"], ex["foot"]],
                       list(INPUTS), list(OUTPUTS))
