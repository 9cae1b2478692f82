"""gaitopt: gait programs and the optimal distribution of driving forces of walking machines.

Implements Telegin & Fedorov (2014), "Optimal distribution of driving forces and
moments of walking apparatus with three-part limbs", symbolically in CasADi.

Layers, each importing only those below it: :mod:`gaitopt.machine` (the model and its
files), :mod:`gaitopt.mechanics` (kinematics, dynamics (1)-(5), distribution (6)-(12)),
:mod:`gaitopt.gait` (gait programs), :mod:`gaitopt.results` (results, plots),
:mod:`gaitopt.optimize` (problems, the NLP, IPOPT), :mod:`gaitopt.sweeps`, and the
:mod:`gaitopt.cli`; :mod:`gaitopt.conventions` and :mod:`gaitopt.errors` are the ground floor.
"""
from .errors import (GaitoptError, ModelError, ProblemFileError, URDFError, SingularLegError,
                     NoSupportBasisError, StanceError, GaitError, SolveError, SweepError)
from .machine.model import Inertial, Joint, Leg, Link, Machine
from .mechanics.state import State

__all__ = ["GaitoptError", "ModelError", "ProblemFileError", "URDFError", "SingularLegError",
           "NoSupportBasisError", "StanceError", "GaitError", "SolveError", "SweepError", "Inertial", "Joint",
           "Leg", "Link", "Machine", "State", "load_machine", "distribute", "distribute_batch", "load_problem",
           "solve", "analyze", "load_result", "sweep"]

from .version import __version__  # noqa: F401


#: Public names imported on first use (so that ``import gaitopt`` stays light) -> their module.
_LAZY = {"load_machine": "machine.load", "distribute": "mechanics.pointwise",
         "distribute_batch": "mechanics.pointwise", "Distribution": "mechanics.records",
         "load_problem": "optimize.problem", "solve": "optimize.solver", "analyze": "optimize.solver",
         "load_result": "results.result", "sweep": "sweeps.engine"}


def __getattr__(name):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f"{__name__}.{_LAZY[name]}"), name)
    raise AttributeError(f"module 'gaitopt' has no attribute {name!r}")
