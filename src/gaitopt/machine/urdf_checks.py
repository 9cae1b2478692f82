"""Checks of a URDF document in URDF terms: elements, attributes and their numbers (:func:`check_elements`)."""
from __future__ import annotations

import numpy as np

from ..errors import URDFError

__all__ = ["check_elements"]

#: Numeric attributes of URDF elements: (element, attribute) -> number of values.
_NUMERIC = {("origin", "xyz"): 3, ("origin", "rpy"): 3, ("axis", "xyz"): 3, ("limit", "lower"): 1,
            ("limit", "upper"): 1, ("limit", "effort"): 1, ("limit", "velocity"): 1, ("mass", "value"): 1,
            **{("inertia", a): 1 for a in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")},
            ("dynamics", "damping"): 1, ("dynamics", "friction"): 1, ("box", "size"): 3,
            ("cylinder", "radius"): 1, ("cylinder", "length"): 1, ("sphere", "radius"): 1, ("mesh", "scale"): 3,
            ("color", "rgba"): 4, ("safety_controller", "soft_lower_limit"): 1,
            ("safety_controller", "soft_upper_limit"): 1, ("safety_controller", "k_position"): 1,
            ("safety_controller", "k_velocity"): 1, ("mimic", "multiplier"): 1, ("mimic", "offset"): 1,
            ("calibration", "rising"): 1, ("calibration", "falling"): 1}
#: Attributes a URDF element must have.
_REQUIRED = {"link": ("name",), "joint": ("name", "type"), "parent": ("link",), "child": ("link",),
             "mass": ("value",), "box": ("size",), "cylinder": ("radius", "length"), "sphere": ("radius",),
             "mesh": ("filename",), "mimic": ("joint",)}
#: Largest magnitude of any number of a URDF (limits may be larger, as some URDFs write 1e16 for none).
_MAX_NUMBER = 1e9


def _where(el) -> str:
    """``joint 'FL_HFE' <limit>``: the element and the named link or joint holding it, in URDF terms."""
    owner = el
    while owner is not None and owner.tag not in ("link", "joint"):
        owner = owner.getparent()
    if owner is None or owner is el:
        name = el.get("name")
        return f"<{el.tag}{'' if name is None else f' name={name!r}'}>"
    chain, p = [], el
    while p is not owner:
        chain.append(f"<{p.tag}>")
        p = p.getparent()
    tag = "".join(reversed(chain))
    return f"{owner.tag} '{owner.get('name')}' {tag}"


def _check_numbers(el, attr, n, file) -> None:
    """Attribute ``attr`` of ``el`` holds ``n`` finite numbers within bounds (an axis of a moving joint not zero)."""
    tag, text = el.tag, el.get(attr)
    try:
        values = [float(v) for v in text.split()]
    except ValueError:
        values = None
    if values is None or len(values) != n:
        what = "a number" if n == 1 else f"{n} numbers"
        raise URDFError(f"{_where(el)}: attribute {attr}={text!r} must be {what}", file=file)
    limit = np.inf if tag == "limit" and attr in ("lower", "upper") else _MAX_NUMBER
    if not all(np.isfinite(v) and abs(v) <= limit for v in values):
        raise URDFError(f"{_where(el)}: attribute {attr}={text!r} must be finite"
                        + (f" and within +-{limit:g}" if np.isfinite(limit) else ""), file=file)
    moving = el.getparent() is not None and el.getparent().get("type") in ("revolute", "continuous",
                                                                           "prismatic")
    if tag == "axis" and moving and not any(values):
        raise URDFError(f"{_where(el)}: attribute xyz={text!r} is a zero axis", file=file)


def _check_joint_links(j, file) -> None:
    """Joint ``j`` has exactly one ``<parent link>`` and one ``<child link>``, and they differ."""
    for role in ("parent", "child"):
        found = j.findall(role)
        if len(found) != 1:
            raise URDFError(f"joint '{j.get('name')}': needs exactly one <{role} link=...> element, "
                            f"found {len(found)}", file=file)
        if not (found[0].get("link") or "").strip():
            raise URDFError(f"joint '{j.get('name')}' <{role}>: missing attribute 'link'", file=file)
    if j.find("parent").get("link") == j.find("child").get("link"):
        raise URDFError(f"joint '{j.get('name')}': link '{j.find('child').get('link')}' is its own parent",
                        file=file)


def check_elements(root, file) -> None:
    """The checks of a URDF tree that its reader does not make, with messages in URDF terms.

    Every ``<link>`` and ``<joint>`` has a name, every joint a type and exactly one
    ``<parent link>`` and ``<child link>`` that differ; numeric attributes hold the
    right count of finite numbers within +-1e9 (position limits may be larger); an
    axis is not zero; an ``<inertial>`` has a ``<mass>``.

    Raises
    ------
    URDFError
        Naming the file, the link or joint, the element and the attribute.
    """
    elements = [el for top in root if top.tag in ("link", "joint") for el in top.iter()
                if isinstance(el.tag, str)]
    for el in elements:
        for attr in _REQUIRED.get(el.tag, ()):
            if not (el.get(attr) or "").strip():
                raise URDFError(f"{_where(el)}: missing attribute '{attr}'", file=file)
        for (tag, attr), n in _NUMERIC.items():
            if el.tag == tag and el.get(attr) is not None:
                _check_numbers(el, attr, n, file)
    for j in root.findall("joint"):
        _check_joint_links(j, file)
    for link in root.findall("link"):
        inr = link.find("inertial")
        if inr is not None and (inr.find("mass") is None):
            raise URDFError(f"link '{link.get('name')}' <inertial>: missing element <mass>", file=file)
