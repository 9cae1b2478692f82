"""The mechanics layer: the paper's Sections 2-4, symbolic in CasADi.

- :mod:`~gaitopt.mechanics.state`: :class:`State`, the pointwise contract, and the layout of its vector
  (:func:`~gaitopt.mechanics.state.state_vector`);
- :mod:`~gaitopt.mechanics.attitude`: the roll-pitch-yaw integration over a step, for CasADi and numpy alike;
- :mod:`~gaitopt.mechanics.kinematics`: the recursive omega_ji, eps_ji and point motions;
- :mod:`~gaitopt.mechanics.dynamics`: E_01, E_11 (1)-(2), H (4), leg bases, reactions (5);
- :mod:`~gaitopt.mechanics.distribution`: the elimination (6)-(11), the optimum (12), the KKT form;
- :mod:`~gaitopt.mechanics.pointwise`: :func:`distribute`, :func:`distribute_batch`;
- :mod:`~gaitopt.mechanics.records`: their result records and input parsing;
- :mod:`~gaitopt.mechanics.codegen`: generated C, compiled and cached.

Imports only :mod:`gaitopt.machine` and the ground floor.
"""
import importlib

#: Public name -> submodule that defines it (imported on first use, so that importing the package is light).
_NAMES = {
    "State": "state",
    "stack_states": "state",
    "state_vector": "state",
    "Distributor": "pointwise",
    "distribute": "pointwise",
    "distribute_batch": "pointwise",
    "Distribution": "records",
    "BatchDistribution": "records",
    "kinematics_function": "kinematics",
    "dynamics_function": "dynamics",
    "reactions_function": "dynamics",
    "kkt_function": "distribution",
    "paper_function": "distribution",
    "compile_function": "codegen",
}
__all__ = list(_NAMES)


def __getattr__(name):
    if name in _NAMES:
        return getattr(importlib.import_module(f"{__name__}.{_NAMES[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
