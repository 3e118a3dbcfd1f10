"""Which bodies of a stance are feet: each supporting foot's rigid body (the body named in
``contact.support`` with everything welded to it), and the raised legs' feet — found the same
however a file splits one rigid foot into several links (an ankle link with a sole link, a
foot link and a contact-sensor link, all welded together).
"""

from __future__ import annotations

import mujoco
import numpy as np

from velgain_cli.dynamics import robot_root, subtree_bodies

#: A body of a supporting foot lower than the foot point by more than this [m] is reported.
LOWER_BY = 1e-3


def joints_between(m: mujoco.MjModel, top: int, body: int) -> list[int]:
    """Joint ids on the path from body ``top`` (exclusive) down to ``body`` (inclusive), from
    the torso outwards."""
    chain = []
    b = body
    while b != top:
        if b == 0:
            return []
        chain.append(b)
        b = int(m.body_parentid[b])
    out: list[int] = []
    for b in reversed(chain):
        out += list(range(int(m.body_jntadr[b]), int(m.body_jntadr[b]) + int(m.body_jntnum[b])))
    return out


def rigid_top(m: mujoco.MjModel, body: int, base: int) -> int:
    """The body that carries ``body``'s rigid piece: ``body`` itself if a joint moves it
    against its parent, else its nearest ancestor with a joint (below ``base``), the bodies
    between them welded."""
    while int(m.body_jntnum[body]) == 0 and int(m.body_parentid[body]) not in (0, base):
        body = int(m.body_parentid[body])
    return body


def supporting_foot(m: mujoco.MjModel, body: int, base: int) -> set[int]:
    """The bodies that belong to the supporting foot ``body``: its rigid piece (the body
    carrying the leg's last joint and everything welded to it) and whatever hangs from that
    (a toe joint's link) — none of them is a raised foot."""
    return {int(b) for b in subtree_bodies(m, rigid_top(m, body, base))}


def raised_feet(m: mujoco.MjModel, base: int, support: tuple[int, int],
                legs: list[list[int]]) -> list[int]:
    """The other legs' feet: leaf bodies of the robot at the supporting legs' joint depth or
    deeper that belong neither to a supporting leg nor to a supporting foot."""
    taken: set[int] = set()
    for f in support:
        taken |= supporting_foot(m, f, base)
        b = f
        while b not in (0, base):
            taken.add(b)
            b = int(m.body_parentid[b])
    depth = min(len(leg) for leg in legs)
    parents = {int(m.body_parentid[c]) for c in range(1, m.nbody)}
    return [b for b in range(1, m.nbody)
            if b not in parents and b not in taken and robot_root(m, b) == base
            and len(joints_between(m, base, b)) >= depth]


def lower_than_foot(m: mujoco.MjModel, d: mujoco.MjData, body: int, point: np.ndarray,
                    base: int) -> list[tuple[str, float]]:
    """Bodies of the supporting foot ``body`` whose origins lie more than :data:`LOWER_BY`
    below its foot point ``point`` (in ``body``'s frame) at the kinematics in ``d`` (the
    reference stance, torso level): (name, how much lower [m]), lowest first. A foot named by
    its ankle link stands on the ankle's origin; a sole link welded below it is such a body."""
    foot = d.xpos[body] + d.xmat[body].reshape(3, 3) @ point
    out = [(m.body(b).name, float(foot[2] - d.xpos[b][2])) for b in supporting_foot(m, body, base)]
    return sorted([x for x in out if x[1] > LOWER_BY], key=lambda x: -x[1])
