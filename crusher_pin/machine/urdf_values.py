"""A URDF's numbers checked before Pinocchio reads it: what a parser would drop or accept
silently (urdfdom drops a NaN origin with a C++ "Error:" line and carries on; Pinocchio takes
a negative mass) is refused here, naming the element and the attribute.

Checked, for every link and joint: every ``<origin>`` (inertial, visual, collision, joint) has
finite ``xyz`` and ``rpy``; an ``<inertial>``'s mass is finite and >= 0 (a link without
``<inertial>`` is massless) and its inertia is finite, positive semi-definite and meets the
triangle inequality of principal moments (I1 + I2 >= I3); a joint's axis is finite and not
zero, its limits finite.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np

from ..errors import URDFError

INERTIA_TOLERANCE = 1e-12  # [kg·m²] relative slack of the PSD and triangle checks
INERTIA_NAMES = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")


def _numbers(where: str, attr: str, text: str | None, n: int, default: str | None) -> np.ndarray:
    if text is None:
        if default is None:
            raise URDFError(f"{where}: attribute {attr} is missing")
        text = default
    try:
        v = np.array([float(x) for x in text.split()])
    except ValueError:
        raise URDFError(f"{where}: {attr}={text!r} is not {n} number(s)") from None
    if v.shape != (n,) or not np.all(np.isfinite(v)):
        raise URDFError(f"{where}: {attr}={text!r} must be {n} finite number(s)")
    return v


def _origin(where: str, elem: ET.Element) -> None:
    o = elem.find("origin")
    if o is not None:
        for attr in ("xyz", "rpy"):
            _numbers(f"{where} <origin>", attr, o.get(attr), 3, "0 0 0")


def _inertial(where: str, inertial: ET.Element) -> None:
    _origin(f"{where} <inertial>", inertial)
    mass = inertial.find("mass")
    if mass is None:
        raise URDFError(f"{where} <inertial>: no <mass>")
    (m,) = _numbers(f"{where} <inertial><mass>", "value", mass.get("value"), 1, None)
    if m < 0:
        raise URDFError(f"{where} <inertial><mass value=\"{mass.get('value')}\">: a mass must be "
                        f">= 0 kg (leave out <inertial> for a massless link)")
    inertia = inertial.find("inertia")
    if inertia is None:
        return
    ixx, ixy, ixz, iyy, iyz, izz = (
        _numbers(f"{where} <inertial><inertia>", k, inertia.get(k), 1, "0")[0]
        for k in INERTIA_NAMES)
    w = np.linalg.eigvalsh(np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]))
    slack = INERTIA_TOLERANCE * max(1.0, float(np.abs(w).max()))
    if w[0] < -slack:
        raise URDFError(f"{where} <inertial><inertia>: not positive semi-definite (principal "
                        f"moments {', '.join(f'{x:.4g}' for x in w)} kg·m²)")
    if w[0] + w[1] < w[2] - slack:
        raise URDFError(f"{where} <inertial><inertia>: principal moments "
                        f"{', '.join(f'{x:.4g}' for x in w)} kg·m² break the triangle inequality "
                        f"I1 + I2 >= I3 (no rigid body has them)")


def check_urdf_values(text: str, source: str) -> ET.Element:
    """Parse ``text`` (the URDF of ``source``, for messages) and check its numbers; returns the
    root element. :class:`URDFError` names the link or joint, the element and the attribute."""
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise URDFError(f"{source}: malformed URDF XML: {exc}") from None
    for link in root.findall("link"):
        where = f"{source}: link {link.get('name')!r}"
        inertial = link.find("inertial")
        if inertial is not None:
            _inertial(where, inertial)
        for tag in ("visual", "collision"):
            for k, elem in enumerate(link.findall(tag)):
                _origin(f"{where} <{tag}> #{k + 1}", elem)
    for joint in root.findall("joint"):
        where = f"{source}: joint {joint.get('name')!r}"
        _origin(where, joint)
        axis = joint.find("axis")
        if axis is not None:
            a = _numbers(f"{where} <axis>", "xyz", axis.get("xyz"), 3, "1 0 0")
            if not np.linalg.norm(a) > 0:
                raise URDFError(f"{where} <axis xyz=\"{axis.get('xyz')}\">: a zero axis")
        limit = joint.find("limit")
        if limit is not None:
            for attr in ("lower", "upper", "effort", "velocity"):
                if limit.get(attr) is not None:
                    _numbers(f"{where} <limit>", attr, limit.get(attr), 1, None)
    return root
