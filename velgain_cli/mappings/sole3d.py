"""A compliant rectangular sole in 3-D on a floating base (IJRR Sec. 3 per sole axis, Sec. 6).

Sec. 3 replaces a flat sole of length l on ground of stiffness K by a rigid rolling foot of
radius ρ = K l²/(m g) whose lowest point at the neutral pose is the sole centre. In 3-D the same
is done along each sole axis — the foot body's x and y (the sole normal is its z axis): radii
ρ_x = K_x l_x²/(m g), ρ_y = K_y l_y²/(m g). This is a small-tilt extension of the paper's
planar result (exact at the flat sole for rocking about either axis; how the two combine at
larger tilts is a modelling choice).

The rocker is an ellipsoid with semi-axes (a, b, c) = (√(ρ_x c), √(ρ_y c), c), c = √(ρ_x ρ_y),
centred c above the sole centre: its radii of curvature at the lowest point are a²/c = ρ_x and
b²/c = ρ_y, and it is a sphere of radius ρ where ρ_x = ρ_y. The mapping is the floating-base
point contact with the contact point moving over the ellipsoid as the foot turns (Eqs. 43–44:
the material point under the foot does not move; the support point moves by J_s ḋ).

Spec: ``floating_base: true`` (or a model with a free joint) and ``contact: {type: area, foot:
{body: B, size: [l_x, l_y], center: [x, y, z]}, stiffness: K or [K_x, K_y], g: 9.81}``.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from velgain_cli import model as mdl
from velgain_cli.dynamics import robot_root
from velgain_cli.errors import SpecError
from velgain_cli.gainmath import Frame
from velgain_cli.mapping import ContactGeometry, PrincipalRadius, SimConstraints
from velgain_cli.mappings.area import equivalent_radius
from velgain_cli.mappings.floating import FloatingContact
from velgain_cli.mappings.outline import ellipsoid_outlines
from velgain_cli.mappings.registry import register
from velgain_cli.mappings.shapes import (
    ellipsoid_support,
    ellipsoid_support_many,
    principal_radii,
)
from velgain_cli.problem import Problem, actuated_joints, key_path, make_problem, on_body, robot

if TYPE_CHECKING:
    from velgain_cli.model import LoadedModel
    from velgain_cli.spec import Contact, Spec

NOTE = ("compliant sole as an equivalent ellipsoid rocker: radius K l^2/(m g) along each sole "
        "axis (IJRR Sec. 3 per principal axis), a small-tilt extension of the paper's planar "
        "result")


def rocker_semi_axes(rho_x: float, rho_y: float) -> tuple[float, float, float]:
    """Semi-axes (a, b, c) [m] of the ellipsoid whose radii of curvature at its lowest point
    are ρ_x (x–z section) and ρ_y (y–z section): a²/c = ρ_x, b²/c = ρ_y with c = √(ρ_x ρ_y)."""
    c = math.sqrt(rho_x * rho_y)
    return math.sqrt(rho_x * c), math.sqrt(rho_y * c), c


class FloatingSole(FloatingContact):
    """The floating base on a sole rocking as an ellipsoid (see the module docstring).

    Args:
        semi_axes: (a, b, c) along the foot body's x, y, z [m]; center: the ellipsoid's centre in
            the foot body's frame [m]; radii: (ρ_x, ρ_y) [m]; the rest as for
            :class:`~velgain_cli.mappings.floating.FloatingContact`.
    """

    def __init__(self, model, body: int, semi_axes, center, radii, actuated_dofs, robot_dofs,
                 names, **opts) -> None:
        super().__init__(model, body, np.zeros(3), None, actuated_dofs, robot_dofs, names, **opts)
        self.A2 = np.asarray(semi_axes, float) ** 2
        self.center = np.asarray(center, float)
        self.radii = tuple(float(r) for r in radii)

    def _local(self, R: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        return ellipsoid_support(self.A2, self.center, R.T @ (-self.up))

    def _local_many(self, R: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        return ellipsoid_support_many(self.A2, self.center,
                                      np.einsum("nji,j->ni", R, -self.up))

    def contact_radius(self, q: np.ndarray) -> float | None:
        """The smaller of the sole's equivalent radii (the stabler axis has the larger one)."""
        return min(self.radii)

    def contact_radii(self, q: np.ndarray) -> tuple[PrincipalRadius, ...]:
        """The sole's equivalent radii K_x l_x²/(m g) along the foot's x and K_y l_y²/(m g) along
        its y (the rocker's radii at the flat sole: parameters of the model, the same at every
        configuration); the directions are those axes in the world at ``q``."""
        d = mujoco.MjData(self.model)
        d.qpos[:] = q
        mujoco.mj_kinematics(self.model, d)
        R = d.xmat[self.body].reshape(3, 3)
        return principal_radii(self.model.body(self.body).name, R,
                               [(self.radii[0], np.eye(3)[0]), (self.radii[1], np.eye(3)[1])])

    def contact_geometry(self, d: mujoco.MjData) -> ContactGeometry:
        return ContactGeometry(outlines=tuple(ellipsoid_outlines(self.A2, self.center, self.body, d)))

    def note(self) -> str | None:
        return NOTE

    def passive_velocity(self, model: mujoco.MjModel, q: np.ndarray, qvel: np.ndarray) -> np.ndarray:
        """θ̇_p: the foot's world angular velocity."""
        d = mujoco.MjData(model)
        d.qpos[:] = q
        mujoco.mj_kinematics(model, d)
        mujoco.mj_comPos(model, d)
        jr = np.zeros((3, model.nv))
        mujoco.mj_jacBody(model, d, None, jr, self.body)
        return jr @ qvel

    def sim_constraints(self, model: mujoco.MjModel, q: np.ndarray) -> SimConstraints:
        """The rocker rolls on a real plane contact, preloaded by gravity (as a 3-D rolling
        foot)."""
        return SimConstraints(rolling_ellipsoid=(model.body(self.body).name, np.sqrt(self.A2),
                                                 self.center.copy()),
                              impulse=1e-4, subtract_unforced=True)


@register("area", form="a compliant sole of a floating base (foot: {body, size: [l_x, l_y], "
          "center}, stiffness: K or [K_x, K_y])", applies=lambda contact, model: not contact.joints)
def bind(loaded: LoadedModel, spec: Spec, contact: Contact, d: mujoco.MjData) -> Problem:
    """A floating-base robot on a compliant rectangular sole (3-D)."""
    m = loaded.model
    foot = contact.foot
    if foot is None or foot.size is None or contact.stiffness is None:
        raise SpecError(f"{key_path(spec, 'contact')}: an area contact needs foot: {{body, size: "
                        "[l_x, l_y], center}} and stiffness:")
    if len(foot.size) != 2:
        raise SpecError(f"{key_path(spec, 'contact.foot.size')}: a sole has two sides [l_x, l_y]")
    body = mdl.body_id(m, foot.body, key_path(spec, "contact.foot.body"))
    on_body(m, body, foot.center, key_path(spec, "contact.foot.center"), "the sole centre")
    root = robot_root(m, body)
    first = int(m.body_jntadr[root])
    if m.body_jntnum[root] < 1 or mdl.joint_kind(m, first) != "free":
        raise SpecError(f"{key_path(spec, 'floating_base')}: the robot's root '{m.body(root).name}' "
                        "has no free joint; set floating_base: true (or give contact.joints: "
                        "[x, z, roll] for a planar sole)")
    if spec.balanced:
        raise SpecError(f"{key_path(spec, 'balanced')}: not for a compliant sole (the contact "
                        "moves as it rocks); level: true puts the sole flat")
    g = contact.g if contact.g is not None else spec.g
    mass = float(m.body_subtreemass[root])
    kx = contact.stiffness
    ky = contact.stiffness_y if contact.stiffness_y is not None else kx
    rho = (equivalent_radius(kx, foot.size[0], mass, g), equivalent_radius(ky, foot.size[1], mass, g))
    semi = rocker_semi_axes(*rho)
    center = np.asarray(foot.center, float) + np.array([0.0, 0.0, semi[2]])
    robot_jids, _, robot_dofs = robot(m, root)
    act = actuated_joints(m, spec, robot_jids, (m.joint(first).name,))
    act_dofs = [int(mdl.joint_dofs(m, mdl.joint_id(m, j))[0]) for j in act]
    up = np.asarray(spec.up)
    names = ["omega_x", "omega_y", "omega_z"] + act
    mapping = FloatingSole(m, body, semi, center, rho, act_dofs, robot_dofs, names, free=first,
                           up=up, level=spec.level)
    return make_problem(loaded, spec, mapping, Frame.spatial(up), root, act, (foot.body,),
                        contact_bodies=(body,))
