"""What to try when a solve fails, and what can be known to fail before it runs.

- :func:`advice`: for a failed :class:`~gaitopt.optimize.solver.Solution`, the keys to change, their values
  and why, from how it failed: IPOPT did not converge (by the kind of the worst violated row), or the plan
  holds at its points but not between them (by the bound that fails there).
- :func:`check_feasibility`: the bounds of a problem that no plan can meet, found before the solve from
  statics alone: the minimum normal force against the machine's weight, the friction a slope needs.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ProblemFileError

__all__ = ["Suggestion", "advice", "check_feasibility"]


@dataclass(frozen=True)
class Suggestion:
    """One thing to try: ``--set key=value``, and why."""

    key: str
    value: object
    why: str

    def __str__(self) -> str:
        v = self.value
        text = (f"{v:.3g}" if isinstance(v, float) else str(v).lower() if isinstance(v, bool) else str(v))
        return f"--set {self.key}={text}: {self.why}"


def _num(problem, key, default=None):
    v = problem.value(key)
    return default if v is None or isinstance(v, bool) else v


def _slower(problem) -> list:
    """A slower gait: less speed, or a longer cycle."""
    out = []
    v = _num(problem, "gait.speed")
    if isinstance(v, (int, float)) and v > 0:
        out.append(Suggestion("gait.speed", round(0.7 * v, 4), "a slower body needs smaller accelerations and "
                              "driving forces"))
    T = _num(problem, "gait.cycle_time")
    if isinstance(T, (int, float)):
        out.append(Suggestion("gait.cycle_time", round(1.3 * T, 4), "longer phases: slower swings and smaller "
                              "joint velocities"))
    return out


def _between(problem, item) -> list:
    """For a bound that holds at the NLP's points but not between them."""
    s, o = problem.settings, problem.solver_options
    out = []
    if item.name == "motion condition":
        if s.body_acceleration == "constant":
            out.append(Suggestion("solver.body_acceleration", "linear", "the body's accelerations linear on every "
                                  "interval meet the motion conditions at the phase ends too"))
        if o.get("node_spacing", "uniform") == "uniform":
            out.append(Suggestion("solver.node_spacing", "cosine", "shorter intervals next to the stance switches, "
                                  "where the legs' demands change fastest"))
        out.append(Suggestion("solver.nodes_per_phase", 2 * problem.nodes_per_phase, "shorter intervals: a smaller "
                              "miss between the nodes"))
        return out
    out.append(Suggestion("solver.sub_instants", int(s.sub_instants) + 1, f"the {item.name} bound imposed at more "
                          "instants of every interval"))
    out.append(Suggestion("solver.refinements", int(o.get("refinements", 3)) + 3, "more rounds adding points where "
                          "the plan fails between its nodes"))
    out.append(Suggestion("solver.nodes_per_phase", 2 * problem.nodes_per_phase, "shorter intervals"))
    return out


_BY_KIND = {
    "friction": lambda p: _slower(p) + [Suggestion("constraints.mu", round(1.25 * p.settings.mu, 3),
                                                   "if the ground grips better than assumed")],
    "normal force": lambda p: [Suggestion("constraints.min_normal_force", round(0.5 * p.settings.min_normal_force, 3),
                                          "a smaller least normal force on every stance foot")] + _slower(p),
    "effort": lambda p: _slower(p),
    "velocity": lambda p: list(reversed(_slower(p))),
    "height": lambda p: [_wider_heights(p, "a wider band of body heights")],
    "tilt": lambda p: [Suggestion("constraints.attitude", round(1.5 * p.settings.attitude_bound, 4),
                                  "a larger tilt bound")],
    "motion condition": lambda p: [Suggestion("solver.body_acceleration", "linear", "accelerations that can follow "
                                              "what the support allows")] + _slower(p),
    "foot position": lambda p: _shorter_steps(p) or _slower(p),
    "leg conditioning": lambda p: _near_singular(p, "a leg cannot keep away from a singular posture"),
    "continuity": lambda p: _slower(p),
    "periodicity": lambda p: _slower(p),
}


def _out_of_reach(problem, item) -> list:
    """For a foot its leg cannot reach between the points (the dense check's "foot reach"): a leg at the end of
    its reach is singular, and the forces the NLP finds next to it are huge and meaningless, so this comes
    before what the violated rows would suggest."""
    where = f"leg {item.where} cannot reach its foot at t={item.time:.3g} s (by {item.excess:.3g} m)"
    return [_wider_heights(problem, f"{where}: a wider band of body heights lets the body come nearer its "
                                    "footholds"), *_shorter_steps(problem)]


def _near_singular(problem, where: str) -> list:
    """For a leg that comes too near a singular posture (a straight knee; the rows or the dense check's "leg
    conditioning"): its foot is too far from its hip, so the body lower or the steps shorter, or a smaller margin."""
    c = float(problem.value("constraints.leg_conditioning"))
    return [_wider_heights(problem, f"{where}: a wider band of body heights lets the body come nearer its "
                                    "footholds"), *_shorter_steps(problem),
            Suggestion("constraints.leg_conditioning", round(0.5 * c, 4), "a smaller margin from the singular "
                       "postures")]


def _wider_heights(problem, why: str) -> Suggestion:
    """Twice the body's height band (``constraints.height_margin``, its default where the file has none)."""
    return Suggestion("constraints.height_margin", round(2 * float(problem.value("constraints.height_margin")), 4),
                      why)


def _shorter_steps(problem) -> list:
    """Shorter steps by the key the problem gives them with: ``gait.step_length``, or ``gait.speed`` at the same
    cycle time (a file that gives the speed refuses a step length that disagrees with it)."""
    for key in ("gait.step_length", "gait.speed"):
        v = _num(problem, key)
        if isinstance(v, (int, float)) and v > 0:
            return [Suggestion(key, round(0.7 * v, 4), "shorter steps, within the legs' reach")]
    return []


def advice(sol) -> list:
    """What to try for a failed solve (a list of :class:`Suggestion`, most promising first; empty for a success).
    A foot out of its leg's reach between the points comes first (:func:`_out_of_reach`), then a leg near a
    singular posture (:func:`_near_singular`), whatever IPOPT's status."""
    if sol.success:
        return []
    problem = sol.problem
    converged = sol.status in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
    out = []
    reach = [i for i in (sol.dense.violations if sol.dense is not None else ()) if i.name == "foot reach"]
    if reach:
        out += _out_of_reach(problem, reach[0])
    near = [i for i in (sol.dense.violations if sol.dense is not None else ()) if i.name == "leg conditioning"]
    if near:
        i = near[0]
        out += _near_singular(problem, f"leg {i.where} comes near a singular posture at t={i.time:.3g} s "
                                       f"(conditioning {i.value:.3g} against {i.bound:.3g})")
    if converged and not sol.violations and sol.dense is not None and not sol.dense.holds:
        out += _between(problem, sol.dense.violations[0])
    else:
        worst = sol.violations[0] if sol.violations else None
        if worst is not None:
            out += _BY_KIND.get(worst.get("kind"), _slower)(problem)
        if sol.status == "Maximum_Iterations_Exceeded":
            mi = int(problem.solver_options.get("max_iter", 500))
            out.append(Suggestion("solver.max_iter", 2 * mi, "IPOPT stopped at its iteration limit"))
    seen, unique = set(), []
    for s in out:
        if s.key not in seen:
            seen.add(s.key)
            unique.append(s)
    return unique


def check_feasibility(problem) -> None:
    """Refuse bounds that no plan can meet, from statics alone (before any solve).

    - ``constraints.min_normal_force``: over a periodic cycle on level ground the stance feet's normal forces
      carry the machine's weight on average, ``mean over t of sum_stance F_n = M |g|``, so ``f_min`` times the
      mean number of stance feet cannot exceed ``M |g|``.
    - ``constraints.mu`` on a slope: holding the machine on a plane of inclination ``a`` takes ``mu >= tan(a)``.

    Raises
    ------
    ProblemFileError
        Naming the key, the bound and what the machine allows.
    """
    m, s, prog = problem.machine, problem.settings, problem.program
    Mg = m.total_mass * float(np.linalg.norm(m.gravity))
    sch = prog.schedule
    durations = np.diff(np.asarray(sch.boundaries, float))
    counts = np.array([int(np.sum(mask)) for mask in sch.masks])
    mean = float(np.dot(counts, durations) / np.sum(durations)) if np.sum(durations) > 0 else 0.0
    plane = prog.terrain.plane_angle  # None unless the ground is one plane
    if prog.periodic and plane is not None and mean > 0 and s.min_normal_force * mean > Mg * (1 + 1e-9):
        raise ProblemFileError(
            f"{s.min_normal_force:.4g} N on every stance foot cannot be met: the feet stand {mean:.3g} at a time on "
            f"average and carry the machine's weight M |g| = {Mg:.4g} N on average, so the least normal force can be "
            f"at most {Mg / mean:.4g} N", file=problem.file, key="constraints.min_normal_force")
    if plane:  # a slope
        angle = abs(float(plane))
        if s.mu < np.tan(angle) * (1 - 1e-9):
            raise ProblemFileError(
                f"mu = {s.mu:.3g} cannot hold the machine on a slope of {np.degrees(angle):.3g} degrees: standing on it "
                f"takes mu >= tan(angle) = {np.tan(angle):.3g}", file=problem.file, key="constraints.mu")
