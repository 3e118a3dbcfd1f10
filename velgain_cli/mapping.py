"""The mapping interface (design document §1).

A mapping turns independent coordinates θ = [θ_p; θ_a] into the model's configuration and the
velocity map G = ∂q̇_robot/∂θ̇, and says how the contact point moves. Every contact kind is one
mapping; the gain code never asks which one it has. What callers used to probe for (a dof
selection, a rolling foot's curvature, the constraints of a simulated impulse) are hooks here,
with defaults that fit a sharp contact.
"""

from __future__ import annotations

import abc
import functools
from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np


@dataclass(frozen=True, eq=False)
class DenseRows:
    """A velocity map G given by its parts: the *unit rows* (:attr:`MapResult.unit_rows`) and
    the other rows, ``rows`` (nd,) of the robot, whose entries can be nonzero only in the θ
    columns ``cols`` (nc,): ``values`` (N, nd, nc) (a floating base's six rows, nonzero in the
    passive columns and those of the joints between the contact and the base). Everything
    else in G is zero; ``shape`` is G's (nr, nθ)."""

    rows: np.ndarray
    cols: np.ndarray
    values: np.ndarray
    shape: tuple[int, int]


@dataclass(frozen=True, eq=False)
class MapResult:
    """A mapping evaluated at N configurations.

    Attributes:
        qpos: (N, nq) full model configurations (dependent joints filled in).
        G: (N, nr, nθ) velocity map from θ̇ to the robot's dofs, or None when the mapping is a
            plain selection of dofs (:attr:`Mapping.dofs`); use :meth:`Mapping.theta` and
            :meth:`Mapping.lift` rather than reading it. A mapping that gives G by its parts
            (``dense``) passes None here: the dense G is then formed on first use.
        contact: (N, 3) contact point in the world [m].
        contact_rate: (N, 3, nθ) the contact point's velocity per unit θ̇ [m], or None (fixed).
        status: (N,) reason bits the mapping adds (curvature steps), or None.
        unit_rows: (robot rows, θ columns) where G is one, rows that are zero in every other
            column (a joint that is itself a coordinate), or None: lets the projected inertia
            skip them (:mod:`velgain_cli.dynamics.rows`).
        dense: G's other rows and the only columns they fill (:class:`DenseRows`), or None.
    """

    qpos: np.ndarray
    G_given: np.ndarray | None
    contact: np.ndarray
    contact_rate: np.ndarray | None
    status: np.ndarray | None = None
    unit_rows: tuple[np.ndarray, np.ndarray] | None = None
    dense: DenseRows | None = None

    @functools.cached_property
    def G(self) -> np.ndarray | None:
        """The velocity map (N, nr, nθ): as given, or formed from its parts (``dense`` and
        ``unit_rows``; a broadcast one when ``dense.values`` is)."""
        if self.G_given is not None or self.dense is None:
            return self.G_given
        dn, unit = self.dense, self.unit_rows
        assert unit is not None
        v = dn.values
        one = v.shape[0] > 0 and v.strides[0] == 0
        N = v.shape[0]
        G = np.zeros((1 if one else N,) + tuple(dn.shape))
        G[:, dn.rows[:, None], dn.cols[None, :]] = v[:1] if one else v
        G[:, unit[0], unit[1]] = 1.0
        return np.broadcast_to(G[0], (N,) + G.shape[1:]) if one else G


@dataclass(frozen=True, eq=False)
class SimConstraints:
    """What a simulated impulse (``velgain verify``) must add to the model to reproduce the
    mapping's constraints.

    Attributes:
        joint_ties: ``(joint, other joint or None, a0, a1)``: joint = a0 + a1 · other.
        linear_ties: ``((joint, coefficient), ...)``: Σ coefficient · joint held at its value
            (a fixed tendon kept constant: the velocity constraint Σ c_j q̇_j = 0 of a dependent
            joint that follows several others).
        points: ``(body name, point in the body frame)`` held to where they are now.
        welds: body names held in all six freedoms where they are now (a flat foot) —
            relative to the pendulum's first body where there is a ``pendulum`` (the feet rock
            with θ1 about the foot line), else to the world.
        rolling_ellipsoid: ``(foot body name, semi-axes, centre)`` for a foot that rolls on a
            real plane contact (no joint equality can tie its slides to a ball).
        impulse: the impulse [N m s] to apply (small where a real contact must stay loaded).
        subtract_unforced: subtract a step without the impulse (a preloaded real contact).
        pendulum: ``(axis, foot point, hip point, torso body)``: the torso welded to a virtual
            double pendulum — hinges ``theta1`` about the foot line and ``theta2`` about the
            parallel hip line (a stance); the impulse goes to ``theta2``.
    """

    joint_ties: tuple[tuple[str, str | None, float, float], ...] = ()
    linear_ties: tuple[tuple[tuple[str, float], ...], ...] = ()
    points: tuple[tuple[str, np.ndarray], ...] = ()
    welds: tuple[str, ...] = ()
    rolling_ellipsoid: tuple[str, np.ndarray, np.ndarray] | None = None
    impulse: float = 1.0
    subtract_unforced: bool = False
    pendulum: tuple[np.ndarray, np.ndarray, np.ndarray, str] | None = None


def sim_options(spec: mujoco.MjSpec, timestep: float, *extra: mujoco.mjtDisableBit) -> None:
    """The options of velgain's own simulations (``verify``'s impulse, ``balance``'s run) on
    ``spec``: semi-implicit Euler at ``timestep``, and contacts, springs, dampers, limits,
    friction loss and actuation off (the mapping's constraints stand in for the ground), with
    the ``extra`` flags."""
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_EULER
    spec.option.timestep = timestep
    B = mujoco.mjtDisableBit
    for flag in (B.mjDSBL_CONTACT, B.mjDSBL_SPRING, B.mjDSBL_DAMPER, B.mjDSBL_LIMIT,
                 B.mjDSBL_FRICTIONLOSS, B.mjDSBL_ACTUATION, *extra):
        spec.option.disableflags |= int(flag)


def add_joint_tie(spec: mujoco.MjSpec, tie: tuple[str, str | None, float, float],
                  solref, solimp) -> None:
    """A :attr:`SimConstraints.joint_ties` entry as a joint equality: joint = a0 + a1 · other."""
    j1, j2, a0, a1 = tie
    e = spec.add_equality()
    e.type = mujoco.mjtEq.mjEQ_JOINT
    e.name1 = j1
    if j2:
        e.name2 = j2
    e.data[:5] = [a0, a1, 0.0, 0.0, 0.0]
    e.solref, e.solimp = solref, solimp


def add_linear_tie(spec: mujoco.MjSpec, name: str, terms: Sequence[tuple[str, float]], solref,
                   solimp, data0: float | None = None) -> None:
    """A :attr:`SimConstraints.linear_ties` entry as a fixed tendon ``name`` (Σ c_j q_j) held by
    a tendon equality; ``data0`` its first coefficient (None: MuJoCo's default)."""
    t = spec.add_tendon()
    t.name = name
    for jname, coef in terms:
        t.wrap_joint(jname, float(coef))
    e = spec.add_equality()
    e.type = mujoco.mjtEq.mjEQ_TENDON
    e.objtype = mujoco.mjtObj.mjOBJ_TENDON
    e.name1 = name
    if data0 is not None:
        e.data[:5] = [data0, 0.0, 0.0, 0.0, 0.0]
    e.solref, e.solimp = solref, solimp


def add_connect(spec: mujoco.MjSpec, body: str, point, solref, solimp) -> None:
    """A :attr:`SimConstraints.points` entry as a connect equality (its world anchor is set
    after compiling, where the point is)."""
    e = spec.add_equality()
    e.type = mujoco.mjtEq.mjEQ_CONNECT
    e.name1 = body
    e.objtype = mujoco.mjtObj.mjOBJ_BODY
    e.data[:3] = point
    e.solref, e.solimp = solref, solimp


@dataclass(frozen=True, eq=False)
class ContactGeometry:
    """The contact's shape for a drawing (world frame [m]).

    Attributes:
        outlines: closed curves, each (k, 3): a rolling foot's or a rocker's outline.
        points: the points it stands on (two feet, two ends of a toe line), each (3,); the
            drawing joins them.
    """

    outlines: tuple[np.ndarray, ...] = ()
    points: tuple[np.ndarray, ...] = ()


@dataclass(frozen=True)
class PrincipalRadius:
    """A 3-D foot's radius of curvature in one principal section at the contact.

    Attributes:
        radius: the radius of curvature [m] of the foot's section through the contact normal
            and ``body_axis``.
        body: the foot body's name.
        body_axis: (3,) the section's tangent direction, a unit vector in the foot body's frame
            (its largest component positive).
        direction: (3,) ``body_axis`` in world coordinates at the configuration.
    """

    radius: float
    body: str
    body_axis: tuple[float, float, float]
    direction: tuple[float, float, float]


class Mapping(abc.ABC):
    """Base class of every contact kind.

    Args:
        names: (nθ,) names of the independent velocity coordinates.
        passive: indices into θ of the passive contact freedoms.
        actuated: indices into θ of the actuated coordinates.
        dofs: robot-dof index (into the robot's dofs) of each θ when G is a selection, else None.
        dependent: model joint names whose values the mapping computes (not user inputs).

    Raises:
        ValueError: inconsistent names or indices (a programming error, not a user's).
    """

    def __init__(self, names: Sequence[str], passive: Sequence[int] | np.ndarray,
                 actuated: Sequence[int] | np.ndarray, dofs: Sequence[int] | np.ndarray | None = None,
                 dependent: Sequence[str] = ()) -> None:
        self.names: tuple[str, ...] = tuple(names)
        self.passive: np.ndarray = np.asarray(passive, int).reshape(-1)
        self.actuated: np.ndarray = np.asarray(actuated, int).reshape(-1)
        self.dofs: np.ndarray | None = None if dofs is None else np.asarray(dofs, int).reshape(-1)
        self.dependent: tuple[str, ...] = tuple(dependent)
        n = len(self.names)
        both = np.concatenate([self.passive, self.actuated])
        if len(set(self.names)) != n:
            raise ValueError(f"mapping coordinate names repeat: {self.names}")
        if len(self.passive) == 0:
            raise ValueError("a mapping needs at least one passive coordinate")
        if len(both) != n or sorted(both.tolist()) != list(range(n)):
            raise ValueError(f"passive {self.passive.tolist()} and actuated "
                             f"{self.actuated.tolist()} must split the {n} coordinates")
        if self.dofs is not None and len(self.dofs) != n:
            raise ValueError("a selection mapping needs one robot dof per coordinate")

    # ---- the mapping itself -------------------------------------------------------------------

    @abc.abstractmethod
    def apply(self, qpos: np.ndarray) -> MapResult:
        """Evaluate at (N, nq) configurations (dependent joints are recomputed)."""

    def theta(self, mr: MapResult, H: np.ndarray, J: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """H_θ = GᵀHG (N, nθ, nθ) and J_θ = JG (N, r, nθ) from robot-dof H (N, nr, nr) and
        J (N, r, nr) (footnote 1 of the paper)."""
        if mr.G is None:
            sel = self.dofs
            assert sel is not None
            if len(sel) == H.shape[-1] and np.array_equal(sel, np.arange(len(sel))):
                return H, J
            return H[:, sel[:, None], sel[None, :]], J[:, :, sel]
        G = mr.G
        return np.swapaxes(G, 1, 2) @ H @ G, J @ G

    def lift(self, mr: MapResult, i: int, dtheta: np.ndarray, nr: int) -> np.ndarray:
        """Robot-dof velocities (nr,) or (nr, k) of θ̇ (nθ,) or (nθ, k) at point ``i``."""
        if mr.G is None:
            assert self.dofs is not None
            out = np.zeros((nr,) + dtheta.shape[1:])
            out[self.dofs] = dtheta
            return out
        return mr.G[i] @ dtheta

    def velocity_map(self, mr: MapResult, i: int, nr: int) -> np.ndarray:
        """G (nr, nθ) at point ``i``, materialised."""
        return self.lift(mr, i, np.eye(len(self.names)), nr)

    def complete(self, q: np.ndarray) -> np.ndarray:
        """A configuration (nq,) meeting the mapping's own conditions, from one built from the
        user's joint values (``Problem.configuration``); default: ``q`` unchanged."""
        return q

    def defaults(self) -> dict[str, float]:
        """Joint values [rad, m] a configuration starts from, on top of the model's reference,
        where the user gives none (``Problem.configuration``; a stance's raised legs stand in
        its default configuration); default: none."""
        return {}

    # ---- hooks for reports and verification ---------------------------------------------------

    def contact_radius(self, q: np.ndarray) -> float | None:
        """The foot's radius of curvature at the contact [m] (inf on a flat side), or None
        for a sharp contact (a point or an edge). A 3-D foot with two principal radii
        (:meth:`contact_radii`) gives the smaller one."""
        return None

    def contact_radii(self, q: np.ndarray) -> tuple[PrincipalRadius, ...] | None:
        """A 3-D foot's two principal radii of curvature at the contact, each with its axis;
        None where the contact has fewer curvatures (sharp, or planar)."""
        return None

    def with_side(self, side: str) -> Mapping:
        """The mapping that evaluates a curvature step as the limit from ``side`` (``left`` or
        ``right``); the same mapping where there are no steps."""
        return self

    def passive_dofs(self, model: mujoco.MjModel) -> list[int]:
        """Model dof indices whose simulated velocity is θ̇_p, for the contact point's own
        motion in a simulated impulse; empty where the contact point is fixed."""
        return []

    def passive_velocity(self, model: mujoco.MjModel, q: np.ndarray, qvel: np.ndarray) -> np.ndarray:
        """θ̇_p (np,) of model velocities ``qvel`` (nv,) at ``q`` (for a simulated impulse):
        by default the velocities of :meth:`passive_dofs`."""
        return qvel[self.passive_dofs(model)]

    def contact_geometry(self, d: mujoco.MjData) -> ContactGeometry:
        """What a drawing of the contact shows at the kinematics in ``d`` (``mj_kinematics``
        done): a foot's outlines and the points it stands on; nothing for a sharp contact."""
        return ContactGeometry()

    def note(self) -> str | None:
        """A remark on how the contact is modelled, for reports (e.g. an approximation)."""
        return None

    def base_qpos(self, qpos: np.ndarray) -> np.ndarray | None:
        """(N, 7) the floating base's position and quaternion (w, x, y, z) at analysed
        configurations (N, nq) where the mapping turns the base itself (``level``,
        ``balanced``), else None."""
        return None

    def pose_report(self, q: np.ndarray) -> dict:
        """Keys for a gains record saying where the mapping placed the robot at ``q`` (nq,)
        (a stance: ``stance_pose``, its configuration and torso height); default: none."""
        return {}

    def base_pose(self, q: np.ndarray) -> dict | None:
        """The floating base's pose at the analysed configuration ``q`` (nq,) — ``{joint,
        position, quaternion, level, balanced}`` — or None where the mapping does not place a
        floating base."""
        return None

    def sim_constraints(self, model: mujoco.MjModel, q: np.ndarray) -> SimConstraints:
        """The constraints a simulated impulse needs at configuration ``q`` (nq,)."""
        return SimConstraints()
