"""Read a URDF as a :class:`~gaitopt.machine.model.Machine`.

Reading follows three steps. The bytes are parsed with lxml with entity
resolution, network access and DTD loading turned off, and any document that
carries a DOCTYPE (hence possible ENTITY declarations) is refused. The
sanitised tree is then read by yourdfpy (no meshes, no scene graph). Finally
the kinematic tree is reduced: fixed joints are merged (inertias into their
moving parent link or the body, placements into the next moving joint's
origin) and every moving branch hanging off the body must be a chain of exactly
three moving joints: a leg.

URDF cannot express gravity; :func:`gaitopt.machine.urdf_writer.machine_to_urdf`
writes it as a ``<gaitopt gravity="x y z">`` element, with one ``<leg name=...
first_joint=...>`` element per leg so that leg names survive a round trip.
:func:`load_urdf` reads that element back when present.
"""
from __future__ import annotations

import io
import os
import warnings
from pathlib import Path

import numpy as np
from lxml import etree

from ..conventions import GRAVITY_DEFAULT, matrix_to_rpy, rpy_to_matrix
from ..errors import ModelError, URDFError
from .checks import check_machine_ranges, read_regular_file
from .urdf_checks import check_elements
from .model import Inertial, Joint, Leg, Link, Machine

_MOVING = ("revolute", "continuous", "prismatic")
_UNSUPPORTED = ("floating", "planar")
_SEPARATORS = "_-./: "

__all__ = ["load_urdf", "load_urdf_string", "example_robot_data_path", "example_robot_data_root"]


# --------------------------------------------------------------------------- parsing

def _safe_tree(data: bytes, file) -> etree._Element:
    """Parse ``data`` without resolving entities; refuse any DOCTYPE."""
    parser = etree.XMLParser(resolve_entities=False, no_network=True, load_dtd=False,
                             dtd_validation=False, huge_tree=False)
    try:
        root = etree.fromstring(data, parser)
    except etree.XMLSyntaxError as e:
        raise URDFError(f"malformed XML at line {e.lineno}: {e.msg}", file=file) from None
    docinfo = root.getroottree().docinfo
    if docinfo.doctype or docinfo.internalDTD is not None or docinfo.externalDTD is not None:
        raise URDFError("documents with a DOCTYPE or ENTITY declarations are refused", file=file)
    if any(True for _ in root.iter(etree.Entity)):
        raise URDFError("documents with entity references are refused", file=file)
    if root.tag != "robot":
        raise URDFError(f"root element is <{root.tag}>, expected <robot>", file=file)
    return root


def _yourdfpy_robot(root, file):
    """The yourdfpy ``Robot`` of an already sanitised and checked tree."""
    import logging

    import yourdfpy

    logger = logging.getLogger("yourdfpy")
    if not logger.handlers:  # its warnings would reach stderr through logging's last-resort handler
        logger.addHandler(logging.NullHandler())
    import copy

    root = copy.deepcopy(root)
    for el in root.xpath("//visual | //material"):  # appearance only: nothing gaitopt reads, nothing to refuse
        el.getparent().remove(el)
    buf = io.BytesIO(etree.tostring(root))
    try:
        urdf = yourdfpy.URDF.load(buf, build_scene_graph=False, build_collision_scene_graph=False,
                                  load_meshes=False, load_collision_meshes=False)
    except Exception as e:  # anything _check_elements did not foresee
        raise URDFError(f"not a valid URDF ({' '.join(str(e).split()) or 'unreadable element'})",
                        file=file) from None
    return urdf.robot


def _gaitopt_element(root, file):
    """Gravity (3,) [m/s^2] and {first joint name: leg name} from ``<gaitopt>``, if any."""
    elems = root.findall("gaitopt")
    if not elems:
        return GRAVITY_DEFAULT, {}
    if len(elems) > 1:
        raise URDFError("more than one <gaitopt> element", file=file)
    el = elems[0]
    gravity = GRAVITY_DEFAULT
    if el.get("gravity") is not None:
        try:
            gravity = tuple(float(v) for v in el.get("gravity").split())
        except ValueError:
            gravity = ()
        if len(gravity) != 3 or not np.all(np.isfinite(gravity)):
            raise URDFError(f"<gaitopt gravity='{el.get('gravity')}'> must be 3 numbers", file=file)
    names = {}
    for leg in el.findall("leg"):
        if not leg.get("name") or not leg.get("first_joint"):
            raise URDFError("<gaitopt><leg> needs 'name' and 'first_joint' attributes", file=file)
        names[leg.get("first_joint")] = leg.get("name")
    return gravity, names


def _raw_origins(root):
    """{joint name: (xyz, rpy)} exactly as written in the document."""
    out = {}
    for j in root.findall("joint"):
        o = j.find("origin")
        try:
            xyz = tuple(float(v) for v in (o.get("xyz", "0 0 0") if o is not None else "0 0 0").split())
            rpy = tuple(float(v) for v in (o.get("rpy", "0 0 0") if o is not None else "0 0 0").split())
        except ValueError:
            continue
        out[j.get("name")] = (xyz, rpy)
    return out


# --------------------------------------------------------------------------- tree algebra

def _tf(origin) -> np.ndarray:
    return np.eye(4) if origin is None else np.asarray(origin, dtype=float)


def _link_inertial(link):
    """(mass [kg], com (3,) [m], inertia (3, 3) [kg m^2] about com) in the link frame."""
    inr = link.inertial
    if inr is None:
        return 0.0, np.zeros(3), np.zeros((3, 3))
    T = _tf(inr.origin)
    R = T[:3, :3]
    I = np.zeros((3, 3)) if inr.inertia is None else np.asarray(inr.inertia, dtype=float)
    return float(inr.mass or 0.0), T[:3, 3].copy(), R @ I @ R.T


def _merge(parts):
    """Combine [(T (4, 4), mass, com, inertia)] parts into one (mass, com, inertia) in the parent frame.

    Parallel-axis theorem about the combined centre of mass; each part's inertia
    is rotated into the parent frame with ``R I R^T``.
    """
    parts = [p for p in parts if p[1] != 0.0 or np.any(p[3] != 0.0)]
    if not parts:
        return 0.0, np.zeros(3), np.zeros((3, 3))
    if len(parts) == 1 and np.array_equal(parts[0][0], np.eye(4)):
        return parts[0][1], parts[0][2], parts[0][3]
    mass = sum(p[1] for p in parts)
    coms = [T[:3, :3] @ c + T[:3, 3] for T, _, c, _ in parts]
    com = sum(m * c for (_, m, _, _), c in zip(parts, coms)) / mass if mass > 0 else np.zeros(3)
    inertia = np.zeros((3, 3))
    for (T, m, _, I), c in zip(parts, coms):
        R, d = T[:3, :3], c - com
        inertia += R @ I @ R.T + m * (d @ d * np.eye(3) - np.outer(d, d))
    return mass, com, inertia


class _Tree:
    """Link/joint maps of a yourdfpy robot, checked to form a tree."""

    def __init__(self, robot, file):
        self.file = file
        self.links = {}
        for link in robot.links:
            if link.name in self.links:
                raise URDFError(f"link '{link.name}' is defined twice", file=file)
            self.links[link.name] = link
        self.joints = list(robot.joints)
        self.children = {name: [] for name in self.links}
        self.parent_joint = {}
        seen = set()
        for j in self.joints:
            if j.name in seen:
                raise URDFError(f"joint '{j.name}' is defined twice", file=file)
            seen.add(j.name)
            for role, ln in (("parent", j.parent), ("child", j.child)):
                if ln not in self.links:
                    raise URDFError(f"joint '{j.name}': {role} link '{ln}' is not defined", file=file)
            if j.type not in _MOVING + _UNSUPPORTED + ("fixed",):
                raise URDFError(f"joint '{j.name}': unknown type '{j.type}'", file=file)
            if j.child in self.parent_joint:
                raise URDFError(f"link '{j.child}' is the child of two joints "
                                f"('{self.parent_joint[j.child].name}', '{j.name}')", file=file)
            self.parent_joint[j.child] = j
            self.children[j.parent].append(j)
        roots = [n for n in self.links if n not in self.parent_joint]
        if len(roots) != 1:
            raise URDFError(f"the links must form one tree; root links: {roots or 'none (a cycle)'}",
                            file=file)
        self.root = roots[0]
        reached, stack = {self.root}, [self.root]
        while stack:
            for j in self.children[stack.pop()]:
                if j.child not in reached:
                    reached.add(j.child)
                    stack.append(j.child)
        detached = [n for n in self.links if n not in reached]
        if detached:
            raise URDFError(f"links {', '.join(detached)} form a cycle of joints detached from the root link "
                            f"'{self.root}'", file=file)

    def joint(self, name):
        return next(j for j in self.joints if j.name == name)

    def cluster(self, top):
        """Links fixed to ``top``: {name: T_top_link (4, 4)}, and the moving joints leaving them.

        Returns ``(members, exits)`` with ``exits`` a list of (joint, T_top_parent) in
        document order.
        """
        members, stack = {top: np.eye(4)}, [top]
        while stack:
            name = stack.pop()
            for j in self.children[name]:
                if j.type == "fixed":
                    members[j.child] = members[name] @ _tf(j.origin)
                    stack.append(j.child)
        exits = [(j, members[j.parent]) for j in self.joints if j.parent in members and j.type != "fixed"]
        return members, exits

    def inertial(self, members, where):
        parts = [(T, *_link_inertial(self.links[n])) for n, T in members.items()]
        mass, com, inertia = _merge(parts)
        try:
            return Inertial(mass, com, inertia)
        except ModelError as e:
            merged = [n for n in members if n != where]
            extra = f" (merged with fixed links {', '.join(merged)})" if merged else ""
            raise URDFError(f"link '{where}'{extra}: {e.reason}", file=self.file) from None

    def moving_subtree(self, joint):
        """Names of the moving joints at and below ``joint``, depth first."""
        out, stack = [], [joint]
        while stack:
            j = stack.pop()
            if j.type != "fixed":
                out.append(j.name)
            stack.extend(reversed(self.children[j.child]))
        return out


# --------------------------------------------------------------------------- legs

def _leg_name(joint_names):
    """Common prefix of the joint names, cut at a separator (``FL`` from FL_HAA/FL_HFE/FL_KFE)."""
    prefix = os.path.commonprefix(list(joint_names))
    if prefix and not all(n[len(prefix):len(prefix) + 1] in ("",) + tuple(_SEPARATORS) for n in joint_names):
        cut = max(prefix.rfind(s) for s in _SEPARATORS)
        prefix = prefix[:cut + 1] if cut >= 0 else ""
    prefix = prefix.rstrip(_SEPARATORS)
    return prefix or joint_names[0]


def _joint(j, xyz, rpy, file):
    lim = j.limit
    get = (lambda a: None if lim is None else getattr(lim, a))
    lower, upper = (None, None) if j.type == "continuous" else (get("lower"), get("upper"))
    velocity, effort = (None if not v else v for v in (get("velocity"), get("effort")))
    try:
        return Joint(j.name, "revolute" if j.type == "continuous" else j.type, tuple(j.axis), xyz, rpy,
                     lower, upper, velocity, effort)
    except ModelError as e:
        raise URDFError(e.reason, file=file) from None


def _placement(j, T_prefix, raw):
    """origin (xyz, rpy) of moving joint ``j`` after the fixed placement ``T_prefix``."""
    xyz, rpy = raw.get(j.name, (None, None))
    if xyz is None or len(xyz) != 3 or len(rpy) != 3:
        T = _tf(j.origin)
        xyz, rpy = tuple(T[:3, 3]), tuple(matrix_to_rpy(T[:3, :3]))
    if np.array_equal(T_prefix[:3, :3], np.eye(3)):  # keep the written angles exactly
        return tuple(np.asarray(xyz) + T_prefix[:3, 3]), tuple(rpy)
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = rpy_to_matrix(rpy), xyz
    T = T_prefix @ T
    return tuple(T[:3, 3]), tuple(matrix_to_rpy(T[:3, :3]))


def _default_foot_link(tree, members, leg, third, file):
    """The leaf link fixed below the third link (a leaf named like "foot" wins a tie)."""
    leaves = [n for n in members if not tree.children[n]]
    if len(leaves) > 1:
        footish = [n for n in leaves if "foot" in n.lower()]
        if len(footish) != 1:
            raise URDFError(f"leg '{leg}': several leaf links below '{third}' ({', '.join(leaves)}); "
                            f"choose one with feet={{'{leg}': {{'link': ...}}}}", file=file)
        leaves = footish
    return leaves[0]


def _foot(tree, members, leg, third, override, file):
    """Foot point (3,) [m] in the third link's frame.

    ``members`` maps the links fixed to the third link to their transforms (4, 4)
    from it; ``override`` is the ``feet`` entry of the leg, or None.
    """
    offset = np.zeros(3)
    if override is None:
        link = _default_foot_link(tree, members, leg, third, file)
    else:
        if not isinstance(override, dict) or set(override) - {"link", "offset"}:
            raise URDFError(f"feet['{leg}'] must be a dict with keys 'link' and/or 'offset'", file=file)
        link = override.get("link") or _default_foot_link(tree, members, leg, third, file)
        try:
            offset = np.asarray(override.get("offset", (0.0, 0.0, 0.0)), dtype=float).reshape(-1)
        except (TypeError, ValueError):
            offset = np.zeros(0)
        if offset.shape != (3,) or not np.all(np.isfinite(offset)):
            raise URDFError(f"leg '{leg}': feet offset must be 3 numbers, got {override.get('offset')!r}",
                            file=file)
        if link not in members:
            raise URDFError(f"leg '{leg}': foot link '{link}' is not fixed to the third link '{third}' "
                            f"(candidates: {', '.join(members)})", file=file)
    T = members[link]
    return tuple(T[:3, :3] @ offset + T[:3, 3])


def _machine_from_tree(tree, root_el, file, feet, base):
    gravity, named = _gaitopt_element(root_el, file)
    raw = _raw_origins(root_el)
    members, exits = tree.cluster(tree.root)
    base = tree.root if base is None else base
    if base not in tree.links:
        raise URDFError(f"base link '{base}' is not defined", file=file)
    if base not in members:
        raise URDFError(f"base link '{base}' is not fixed to the root link '{tree.root}'", file=file)
    to_base = np.linalg.inv(members[base]) if base != tree.root else np.eye(4)
    members = {n: to_base @ T for n, T in members.items()}
    exits = [(j, to_base @ T) for j, T in exits]
    body = Link(base, tree.inertial(members, base))

    legs = []
    for j1, T1 in exits:
        chain = tree.moving_subtree(j1)
        steps, ok = [(j1, T1)], True
        for _ in range(2):
            _, nxt = tree.cluster(steps[-1][0].child)
            if len(nxt) != 1:
                ok = False
                break
            steps.append(nxt[0])
        ok = ok and len(chain) == 3 and all(j.type in _MOVING for j, _ in steps)
        if ok:
            last_members, last_exits = tree.cluster(steps[-1][0].child)
            ok = not last_exits
        if not ok:
            bad = sorted({tree.joint(n).type for n in chain} & set(_UNSUPPORTED))
            note = f" (unsupported joint types: {', '.join(bad)})" if bad else ""
            raise URDFError(f"the moving branch {' -> '.join(chain)} from '{j1.parent}' has {len(chain)} "
                            f"moving joints{note}; every leg needs a chain of exactly 3"
                            + ("" if note else "; if this branch is not a leg (an arm, a head), lock its joints: "
                               f"lock = {{{chain[0]} = 0.0, ...}} in the [machine] table"), file=file)
        names = [j.name for j, _ in steps]
        legs.append((names, steps, last_members))

    if len(legs) < 4:
        raise URDFError(f"found {len(legs)} legs (three-joint chains), a walking machine needs at least 4",
                        file=file)
    feet = dict(feet or {})
    out = []
    leg_names = [named.get(names[0]) or _leg_name(names) for names, _, _ in legs]
    for leg, (_, steps, last_members) in zip(leg_names, legs):
        joints = tuple(_joint(j, *_placement(j, T, raw), file) for j, T in steps)
        links = tuple(Link(j.child, tree.inertial(tree.cluster(j.child)[0], j.child)) for j, _ in steps)
        foot = _foot(tree, last_members, leg, steps[-1][0].child, feet.pop(leg, None), file)
        try:
            out.append(Leg(leg, joints, links, foot))
        except ModelError as e:
            raise URDFError(e.reason, file=file, leg=leg) from None
    if feet:
        raise URDFError(f"feet given for unknown legs {sorted(feet)} (legs: {', '.join(leg_names)})", file=file)
    try:
        return Machine(root_el.get("name") or "robot", body, tuple(out), gravity)
    except ModelError as e:
        raise URDFError(e.reason, file=file, leg=e.leg) from None


def load_urdf_string(text, feet=None, base=None, file="<string>", locked=None, foot_spheres=False) -> Machine:
    """Read a URDF document given as text or bytes; see :func:`load_urdf`.

    Parameters
    ----------
    text : str or bytes
        The URDF document.
    feet, base
        As in :func:`load_urdf`.
    file : str
        Name used in error messages.
    """
    data = text.encode("utf-8") if isinstance(text, str) else bytes(text)
    with warnings.catch_warnings(), np.errstate(all="raise"):
        warnings.simplefilter("ignore")
        try:
            root = _safe_tree(data, file)
            check_elements(root, file)
            if locked:  # joints of an arm, a head...: fixed at the given positions (urdf_lock.py)
                from .urdf_lock import lock_joints
                lock_joints(root, locked, file)
            tree = _Tree(_yourdfpy_robot(root, file), file)
            machine = _machine_from_tree(tree, root, file, feet, base)
            if foot_spheres:  # contact at the tip of each foot's collision sphere (urdf_feet.py)
                from .urdf_feet import sphere_tips
                machine = sphere_tips(root, machine, file)
        except (FloatingPointError, OverflowError) as e:
            raise URDFError(f"numbers out of range in the machine's links or joints ({e})", file=file) from None
    check_machine_ranges(machine, file, error=URDFError)
    return machine


def load_urdf(path, feet=None, base=None, locked=None, foot_spheres=False) -> Machine:
    """Read a URDF file as a walking machine with three-joint legs.

    Parameters
    ----------
    path : str or Path
        The URDF file. Documents with a DOCTYPE (entity declarations) are refused.
    feet : dict, optional
        ``{leg_name: {"link": link_name, "offset": [x, y, z]}}``: the foot point is
        ``offset`` [m] in the frame of ``link``, a link fixed to the leg's third
        link. By default it is the origin of the leaf link below the third joint.
    base : str, optional
        The body link (default: the root link). It must be fixed to the root.
    locked : dict, optional
        ``{joint_name: position}`` [rad or m]: moving joints to fix at that position
        before the legs are sought, e.g. the joints of an arm
        (:func:`gaitopt.machine.urdf_lock.lock_joints`).
    foot_spheres : bool
        Put each default foot point at the tip of the collision sphere centred there
        (:func:`gaitopt.machine.urdf_feet.sphere_tips`), not at its centre.

    Returns
    -------
    Machine
        Body: the base link with every link fixed to it merged in (inertias by the
        parallel-axis theorem). Legs: the chains of three moving joints, in the
        order the URDF lists their first joints, named after the common prefix of
        their joint names (or the ``<gaitopt>`` element written by
        :func:`machine_to_urdf`). Continuous joints become revolute joints without
        position limits; a velocity or effort limit of 0 means unknown (None).

    Raises
    ------
    URDFError
        Naming the file and the link, joint or chain at fault: malformed XML, a
        DOCTYPE, a moving branch that is not a three-joint chain, fewer than 4 legs,
        an invalid inertia, an unknown ``feet`` leg or link.
    """
    path = Path(path)
    data = read_regular_file(path, URDFError)
    return load_urdf_string(data, feet=feet, base=base, file=path, locked=locked, foot_spheres=foot_spheres)


# --------------------------------------------------------------------------- example-robot-data

#: Prefix of a path inside the example-robot-data wheel, e.g. ``example-robot-data:a1_description/urdf/a1.urdf``.
EXAMPLE_ROBOT_DATA = "example-robot-data:"


def example_robot_data_path(relpath: str) -> Path:
    """Path of a URDF shipped in the ``example-robot-data`` wheel, e.g. ``"solo_description/robots/solo12.urdf"``.

    Raises URDFError when the package or the file is not installed.
    """
    import importlib.metadata

    rel = relpath[len(EXAMPLE_ROBOT_DATA):] if relpath.startswith(EXAMPLE_ROBOT_DATA) else relpath
    try:
        files = importlib.metadata.files("example-robot-data") or ()
    except importlib.metadata.PackageNotFoundError:
        raise URDFError("the package example-robot-data is not installed (pip install example-robot-data)",
                        file=relpath) from None
    suffix = ROBOTS_FOLDER + rel.lstrip("/")
    for f in files:
        if str(f).endswith(suffix):
            return Path(f.locate())
    raise URDFError(_not_in_robot_data(rel.lstrip("/"), files), file=relpath)


#: The folder of the robots inside the example-robot-data wheel's install prefix.
ROBOTS_FOLDER = "share/example-robot-data/robots/"


def example_robot_data_root(files=None) -> Path | None:
    """The installed ``.../share/example-robot-data/robots`` folder (None: the package is not installed)."""
    import importlib.metadata

    if files is None:
        try:
            files = importlib.metadata.files("example-robot-data") or ()
        except importlib.metadata.PackageNotFoundError:
            return None
    for f in files:
        text = str(f)
        if ROBOTS_FOLDER in text:
            located = Path(f.locate())
            depth = len(Path(text.split(ROBOTS_FOLDER, 1)[1]).parts)
            return located.parents[depth - 1] if depth else located
    return None


def _not_in_robot_data(rel: str, files) -> str:
    """What an example-robot-data path that is not installed tried, and what is there instead."""
    root = example_robot_data_root(files)
    if root is None:
        return "no such file in example-robot-data (the package holds no robots folder)"
    inside = [str(f).split(ROBOTS_FOLDER, 1)[1] for f in files if ROBOTS_FOLDER in str(f)]
    robots = sorted({p.split("/", 1)[0] for p in inside if "/" in p})
    top = rel.split("/", 1)[0]
    text = f"no such file in example-robot-data: tried {root / rel}"
    if top in robots:  # the robot is there, the file is not: its URDFs
        urdfs = sorted(p for p in inside if p.startswith(top + "/") and p.lower().endswith(".urdf"))
        return text + (f"; the URDF files of {top}: {', '.join(urdfs)}" if urdfs else f"; {top} holds no URDF file")
    return text + f"; the robot folders there: {', '.join(robots)}"
