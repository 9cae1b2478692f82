"""The plan replayed in MuJoCo (optional dependency ``mujoco``: ``pip install 'gaitopt[sim]'``).

:mod:`~gaitopt.simulate.model` builds the MuJoCo model of a machine (free-floating body, ground,
friction, foot contacts, motors); :mod:`~gaitopt.simulate.replay` drives it with the planned driving
forces plus a joint PD on the planned motion and measures how well the plan is tracked.
"""
