"""The MuJoCo model of a machine: :func:`build_model` and the conversions between gaitopt and MuJoCo states.

The model is compiled from :func:`gaitopt.machine.urdf_writer.machine_to_urdf` (no static-link fusing, no
inertia from geometry, no inertia balancing, so body masses and inertias are the machine's), with:

- a free joint on the body: ``qpos = (p, quat_wxyz, q)``, ``qvel = (v_world, R^T omega, dq)``;
- a ground plane through the world origin, normal to ``-gravity`` (lowered by the foot radius so that a foot
  sphere touches it when its foot point is on the plane), and ``opt.gravity = machine.gravity``;
- one massless sphere of radius :data:`FOOT_RADIUS` and one site at every foot point; these spheres are the only
  geometry that collides, and only with the ground (elliptic cones, condim 3, the plan's friction ``mu``);
- one torque (force) actuator per leg joint, in the machine's joint order, gain 1 (actuator input = GDF);
- joint ranges from the machine's limits;
- stiff contacts: time step 0.5 ms, implicitfast, Newton, impratio 10, solref (0.002, 1),
  solimp (0.95, 0.99, 0.001).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..conventions import rpy_to_matrix
from ..errors import GaitoptError
from ..gait.terrain import Flat, GroundBox, GroundGrid, GroundPlane
from ..machine.model import Machine

__all__ = ["require_mujoco", "SimModel", "build_model", "FOOT_RADIUS", "TIMESTEP", "SOLREF", "SOLIMP"]

#: Radius of the foot contact spheres [m].
FOOT_RADIUS = 0.002
#: Simulation time step [s].
TIMESTEP = 5e-4
#: Contact softness (time constant [s], damping ratio) and impedance (d0, dwidth, width [m]).
SOLREF = (0.002, 1.0)
SOLIMP = (0.95, 0.99, 0.001)

_COMPILER = ('<mujoco><compiler fusestatic="false" inertiafromgeom="false" balanceinertia="false" '
             'discardvisual="false" angle="radian" autolimits="true"/></mujoco>')


def _mujoco_urdf(text: str) -> str:
    """The URDF with MuJoCo's compiler settings, without gaitopt's own element and comments."""
    from lxml import etree

    root = etree.fromstring(text.encode("utf-8"))
    for el in list(root):
        if not isinstance(el.tag, str) or el.tag == "gaitopt":
            root.remove(el)
    root.insert(0, etree.fromstring(_COMPILER))
    return etree.tostring(root, encoding="unicode")


def require_mujoco():
    """The ``mujoco`` module; GaitoptError if it is missing or broken (no ``mujoco.MjSpec``)."""
    try:
        import mujoco
    except ImportError:
        mujoco = None
    if mujoco is None or not hasattr(mujoco, "MjSpec"):
        raise GaitoptError("gaitopt simulate needs mujoco: pip install 'gaitopt[sim]'")
    return mujoco


def _quat_wxyz(R) -> np.ndarray:
    mujoco = require_mujoco()
    q = np.empty(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=float).reshape(-1))
    return q


def _up_quat(up) -> np.ndarray:
    """Quaternion rotating the z axis onto ``up``."""
    z, u = np.array([0.0, 0.0, 1.0]), np.asarray(up, float)
    axis, c = np.cross(z, u), float(np.dot(z, u))
    s = np.linalg.norm(axis)
    if s < 1e-12:
        return np.array([1.0, 0.0, 0.0, 0.0]) if c > 0 else np.array([0.0, 1.0, 0.0, 0.0])
    angle = np.arctan2(s, c)
    return np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * axis / s])


@dataclass(frozen=True, eq=False)
class SimModel:
    """A compiled MuJoCo model of a machine and the addresses of its parts.

    Attributes
    ----------
    machine : Machine
    model : mujoco.MjModel
    body : int
        Body id of the machine's body (carrying the free joint).
    qpos_adr, dof_adr : (N, 3) int
        qpos and qvel addresses of the leg joints (machine order, body outwards).
    actuator : (N, 3) int
        Actuator ids of the leg joints.
    foot_site, foot_body : (N,) int
        Site at each foot point and the body (third link) carrying it.
    up : (3,)
        Unit vector against gravity.
    """

    machine: Machine
    model: object
    body: int
    qpos_adr: np.ndarray
    dof_adr: np.ndarray
    actuator: np.ndarray
    foot_site: np.ndarray
    foot_body: np.ndarray
    up: np.ndarray

    # -- state conversions ----------------------------------------------------------
    def qpos(self, p, rpy, q) -> np.ndarray:
        """(nq,) MuJoCo positions of body position p (3,) [m], URDF rpy (3,) [rad] and joints q (N, 3)."""
        out = np.zeros(self.model.nq)
        out[0:3] = p
        out[3:7] = _quat_wxyz(rpy_to_matrix(rpy))
        out[self.qpos_adr.reshape(-1)] = np.asarray(q, float).reshape(-1)
        return out

    def qvel(self, rpy, v, omega, dq) -> np.ndarray:
        """(nv,) MuJoCo velocities: body origin velocity v and angular velocity omega (world) (3,), dq (N, 3)."""
        out = np.zeros(self.model.nv)
        out[0:3] = v
        out[3:6] = rpy_to_matrix(rpy).T @ np.asarray(omega, float)
        out[self.dof_adr.reshape(-1)] = np.asarray(dq, float).reshape(-1)
        return out

    def qacc(self, rpy, a, eps, ddq) -> np.ndarray:
        """(nv,) MuJoCo accelerations: origin acceleration a, angular acceleration eps (world), ddq (N, 3)."""
        return self.qvel(rpy, a, eps, ddq)

    def joints(self, vector, address=None) -> np.ndarray:
        """(N, 3) leg-joint entries of a MuJoCo vector (``dof_adr`` by default)."""
        adr = self.dof_adr if address is None else address
        return np.asarray(vector)[adr]


def terrain_geoms(spec, terrain, contact: dict) -> None:
    """Add the ground of ``terrain`` to ``spec``'s world: its solids (:meth:`gaitopt.gait.terrain.Terrain.solids`:
    a plane for flat ground or a slope, a plane and a box for a step, a height field for a height map),
    offset by the foot radius (a foot sphere touches them when its foot point is on the terrain; MuJoCo
    triangulates each cell of a height field, the plan interpolates bilinearly: they agree at the grid
    points)."""
    mujoco = require_mujoco()
    up = np.asarray(terrain.up, float)
    world = spec.worldbody

    def plane(shape):
        world.add_geom(name=shape.name, type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 1], quat=_up_quat(shape.normal),
                       pos=shape.height * up - FOOT_RADIUS * np.asarray(shape.normal), **contact)

    def box(shape):
        world.add_geom(name=shape.name, type=mujoco.mjtGeom.mjGEOM_BOX, size=list(shape.half_size),
                       pos=shape.centre - FOOT_RADIUS * up, quat=_quat_wxyz(shape.rotation), **contact)

    def grid(shape):  # up is +Z
        H = np.asarray(shape.heights, float)
        lo, hi = float(H.min()), float(H.max())
        span = max(hi - lo, 1e-6)
        nx, ny = H.shape
        (x0, y0), (dx, dy) = shape.origin, shape.spacing
        rx, ry = (nx - 1) * dx / 2, (ny - 1) * dy / 2
        # MuJoCo's rows run along y and its columns along x; elevation = base + data * size[2]
        hf = spec.add_hfield(name="terrain", size=[rx, ry, span, 0.1], nrow=ny, ncol=nx,
                             userdata=((H.T - lo) / span).reshape(-1).tolist())
        world.add_geom(name=shape.name, type=mujoco.mjtGeom.mjGEOM_HFIELD, hfieldname=hf.name,
                       pos=[x0 + rx, y0 + ry, lo - FOOT_RADIUS], **contact)

    add = {GroundPlane: plane, GroundBox: box, GroundGrid: grid}
    for shape in terrain.solids():
        add[type(shape)](shape)


def build_model(machine: Machine, mu: float, *, effort_limited: bool = False, timestep: float = TIMESTEP,
                terrain=None) -> SimModel:
    """Compile the MuJoCo model of ``machine`` on the ground ``terrain`` (flat by default) with friction ``mu``.

    Parameters
    ----------
    machine : Machine
    mu : float > 0
        Coulomb friction coefficient of the feet on the ground.
    effort_limited : bool
        Clamp each motor to the joint's effort limit (where the machine has one).
    timestep : float
        Simulation time step [s].
    terrain : gaitopt.gait.terrain.Terrain, optional
        The plan's ground (:func:`terrain_geoms`): a tilted plane for a slope, a plane and a box for a step, a
        height field for a height map.

    Returns
    -------
    SimModel

    Raises
    ------
    GaitoptError
        Without mujoco, for a bad ``mu`` or when MuJoCo cannot compile the model.
    """
    mujoco = require_mujoco()
    from ..machine.urdf_writer import machine_to_urdf

    if not (np.isfinite(mu) and mu > 0):
        raise GaitoptError(f"the friction coefficient mu must be > 0, got {mu!r}")
    g = machine.gravity_array
    if np.linalg.norm(g) < 1e-12:
        raise GaitoptError(f"machine '{machine.name}' has no gravity: the ground's normal is undefined")
    up = -g / np.linalg.norm(g)
    urdf = _mujoco_urdf(machine_to_urdf(machine))
    try:
        spec = mujoco.MjSpec.from_string(urdf)
    except Exception as e:  # mujoco raises ValueError with its parser's message
        raise GaitoptError(f"MuJoCo cannot read the machine's URDF: {e}") from None
    opt = spec.option
    opt.timestep = float(timestep)
    opt.gravity = g
    opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    opt.solver = mujoco.mjtSolver.mjSOL_NEWTON
    opt.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    opt.impratio = 10.0
    opt.iterations, opt.ls_iterations = 100, 50
    for geom in spec.geoms:  # the URDF's own shapes are drawn only; the feet alone touch the ground
        geom.contype, geom.conaffinity = 0, 0
    body = spec.body(machine.body.name)
    body.add_freejoint(name=f"{machine.body.name}_free")
    contact = dict(contype=0, conaffinity=1, condim=3, friction=[mu, 0.005, 1e-4], solref=list(SOLREF),
                   solimp=list(SOLIMP) + [0.5, 2.0])
    terrain_geoms(spec, Flat(up=tuple(up)) if terrain is None else terrain, contact)
    for leg in machine.legs:
        link = spec.body(leg.links[2].name)
        link.add_geom(name=f"{leg.name}_foot_sphere", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[FOOT_RADIUS, 0, 0],
                      pos=list(leg.foot), contype=1, conaffinity=0, condim=3, friction=[mu, 0.005, 1e-4],
                      solref=list(SOLREF), solimp=list(SOLIMP) + [0.5, 2.0], mass=0.0)
        link.add_site(name=f"{leg.name}_foot_site", pos=list(leg.foot), size=[FOOT_RADIUS, 0, 0])
        for joint in leg.joints:
            jn = spec.joint(joint.name)
            if joint.lower is not None and joint.upper is not None:
                jn.range = [joint.lower, joint.upper]
                jn.limited = mujoco.mjtLimited.mjLIMITED_TRUE
            else:
                jn.limited = mujoco.mjtLimited.mjLIMITED_FALSE
            act = spec.add_actuator(name=f"{joint.name}_motor", target=joint.name,
                                    trntype=mujoco.mjtTrn.mjTRN_JOINT)
            act.gainprm[0] = 1.0
            if effort_limited and joint.effort is not None:
                act.forcerange = [-joint.effort, joint.effort]
                act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
    try:
        model = spec.compile()
    except Exception as e:
        raise GaitoptError(f"MuJoCo cannot compile the model of machine '{machine.name}': {e}") from None
    obj = mujoco.mjtObj
    ident = lambda kind, name: mujoco.mj_name2id(model, kind, name)
    jid = np.array([[ident(obj.mjOBJ_JOINT, j.name) for j in leg.joints] for leg in machine.legs])
    return SimModel(
        machine=machine, model=model, body=ident(obj.mjOBJ_BODY, machine.body.name),
        qpos_adr=np.asarray(model.jnt_qposadr[jid]), dof_adr=np.asarray(model.jnt_dofadr[jid]),
        actuator=np.array([[ident(obj.mjOBJ_ACTUATOR, f"{j.name}_motor") for j in leg.joints]
                           for leg in machine.legs]),
        foot_site=np.array([ident(obj.mjOBJ_SITE, f"{leg.name}_foot_site") for leg in machine.legs]),
        foot_body=np.array([ident(obj.mjOBJ_BODY, leg.links[2].name) for leg in machine.legs]),
        up=up)
