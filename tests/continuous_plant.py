"""The independent plant (tests/independent_plant.py) for arms with continuous joints.

Pinocchio builds a URDF ``continuous`` joint as a unit-circle joint (two coordinates cos θ,
sin θ; nq > nv), which independent_plant's arrays of n angles cannot drive. The same
physics with one angle per joint is the joint as ``revolute`` with limits far outside any
motion: :func:`revolute_model` builds that model from the URDF text itself (Pinocchio's own
parser, nothing of rledctl), and :func:`continuous_as_revolute` has
``independent_plant.independent_logs`` draw its plants from it.
"""

from __future__ import annotations

import contextlib
import xml.etree.ElementTree as ET

import independent_plant
import pinocchio as pin


def revolute_urdf(text: str, bound: float = 1e4) -> str:
    """The URDF ``text`` with every continuous joint made revolute, ±``bound`` [rad] limits."""
    root = ET.fromstring(text)
    for joint in root.iter("joint"):
        if joint.get("type") != "continuous":
            continue
        joint.set("type", "revolute")
        limit = joint.find("limit")
        if limit is None:
            limit = ET.SubElement(joint, "limit", effort="1e3", velocity="1e3")
        limit.set("lower", str(-bound))
        limit.set("upper", str(bound))
    return ET.tostring(root, encoding="unicode")


def revolute_model(robot) -> pin.Model:
    """Pinocchio's model of ``robot``'s URDF, continuous joints as revolute (one angle each),
    the joints ``robot`` does not actuate locked at 0 (as independent_plant.reduced_model)."""
    with open(robot.urdf_path) as f:
        full = pin.buildModelFromXML(revolute_urdf(f.read()))
    keep = set(robot.joint_names)
    lock = [j for j in range(1, full.njoints) if full.names[j] not in keep]
    return pin.buildReducedModel(full, lock, pin.neutral(full)) if lock else full


@contextlib.contextmanager
def continuous_as_revolute():
    """Within the block, independent_plant draws its arms from :func:`revolute_model`."""
    saved = independent_plant.reduced_model
    independent_plant.reduced_model = revolute_model
    try:
        yield
    finally:
        independent_plant.reduced_model = saved
