"""Which movable joints of a URDF are the arm's, which its gripper's, and mimic relations.

rledctl controls an arm; a gripper's joints (fingers, jaws, their mimic linkages) are not
arm joints by default: :func:`gripper_joints` finds them and
:func:`~rledctl.model.robot.load_robot` locks them (``--actuated-joints`` actuates them).
The rule, on the URDF's joint tree alone (docs/robot_files.md):

A movable joint is a **gripper joint** when every movable joint below it (in its child's
subtree) is a gripper joint — it is *distal*: it carries no arm — and at least one of

1. it mimics another joint, or another joint that it does not carry mimics it (a parallel
   finger, a linkage beside it): a coupled mechanism, as a gripper's is — a joint mimicking
   one above it in the chain is a serial coupling, which leaves the leader an arm joint;
2. its name contains one of :data:`GRIPPER_WORDS` (``finger``, ``gripper``, ``jaw``,
   ``claw``, ``knuckle``, ``thumb``; case-insensitive), or the name of the link it is mounted
   on (its parent link) contains one of them or ``hand`` (a joint on the hand moves a
   finger), or — when nothing movable is below it — its child link's name contains one of
   :data:`GRIPPER_WORDS` (an unnamed finger joint moving ``left_finger``). ``hand`` alone
   does not mark a joint or the link it moves: arms name their last link ``hand``.

Distal-ness keeps a wrist out: the SO-100's ``wrist_roll`` moves a link named ``gripper``
but carries the ``gripper`` joint, and a parallelogram arm's mimic joint carries the rest
of the arm. When the rule would lock every movable joint (the file is a gripper), it
locks none. A mimic joint that is not a gripper joint (it carries arm joints) is an arm
joint; the loader locks a mimic joint only when asked to or by this rule.

A **mimic relation** (``<mimic joint="L" multiplier="m" offset="o"/>`` on joint F) says
q_F = m·q_L + o; :func:`mimic_chains` composes chains of them (F mimics G mimics L) into
q_F = a·q_root + b.
"""

from __future__ import annotations

from collections.abc import Mapping

__all__ = ["GRIPPER_WORDS", "HAND_WORDS", "gripper_joints", "mimic_chains"]

#: Name fragments that mark a gripper joint (matched case-insensitively as substrings).
GRIPPER_WORDS: tuple[str, ...] = ("finger", "gripper", "jaw", "claw", "knuckle", "thumb")
#: ... and that mark the link a gripper joint is mounted on.
HAND_WORDS: tuple[str, ...] = (*GRIPPER_WORDS, "hand")

_MOVING = {"revolute", "continuous", "prismatic"}


def gripper_joints(joints: Mapping[str, Mapping]) -> tuple[str, ...]:
    """The gripper joints of a URDF's joint tree (the rule of the module docstring), in the
    file's joint order.

    Args:
        joints: joint name → {"type", "parent" (link), "child" (link), "mimic" (None or
            {"joint": leader, ...})}, as the URDF checks read them.
    """
    movable = [j for j, v in joints.items() if v["type"] in _MOVING]
    by_parent: dict[str, list[str]] = {}
    for j, v in joints.items():
        by_parent.setdefault(v["parent"], []).append(j)

    def movable_below(j: str) -> list[str]:
        """The first movable joints below ``j`` (through fixed joints)."""
        out, todo = [], list(by_parent.get(joints[j]["child"], ()))
        while todo:
            k = todo.pop()
            if joints[k]["type"] in _MOVING:
                out.append(k)
            else:
                todo.extend(by_parent.get(joints[k]["child"], ()))
        return out

    def carried(j: str) -> set[str]:
        """Every joint in the subtree of ``j``'s child."""
        out, todo = set(), list(by_parent.get(joints[j]["child"], ()))
        while todo:
            k = todo.pop()
            out.add(k)
            todo.extend(by_parent.get(joints[k]["child"], ()))
        return out

    coupled = set()
    for j in movable:
        mimic = joints[j]["mimic"]
        if mimic is not None:
            coupled.add(j)
            if j not in carried(mimic["joint"]):
                coupled.add(mimic["joint"])
    memo: dict[str, bool] = {}

    def is_gripper(j: str) -> bool:
        if j not in memo:
            below = movable_below(j)
            named = (
                _named(j, GRIPPER_WORDS)
                or _named(joints[j]["parent"], HAND_WORDS)
                or (not below and _named(joints[j]["child"], GRIPPER_WORDS))
            )
            memo[j] = (j in coupled or named) and all(is_gripper(k) for k in below)
        return memo[j]

    found = tuple(j for j in movable if is_gripper(j))
    return () if len(found) == len(movable) else found


def mimic_chains(joints: Mapping[str, Mapping]) -> dict[str, tuple[str, float, float]]:
    """follower → (root, a, b): q_follower = a·q_root + b, for every mimic joint, with chains
    composed to the first joint that mimics none (the URDF checks refuse loops)."""
    out: dict[str, tuple[str, float, float]] = {}
    for j, v in joints.items():
        if v["type"] not in _MOVING or v["mimic"] is None:
            continue
        a, b, k = 1.0, 0.0, j
        while joints[k]["mimic"] is not None:
            m = joints[k]["mimic"]
            a, b = a * m["multiplier"], b + a * m["offset"]
            k = m["joint"]
        out[j] = (k, a, b)
    return out


def _named(name: str, words: tuple[str, ...]) -> bool:
    low = name.lower()
    return any(word in low for word in words)
