"""One view: the bound problem, the current joint values, and every redraw after a change.

A change (a slider, a toggle, a map click) is one single-point evaluation through
:func:`velgain_cli.api.gains` — the code of ``velgain gains`` — then the robot posed at the
record's configuration (``ev.qpos``: dependent joints and a levelled / balanced base filled in),
the CoM with its plumb line to the ground, the contact, the selected joint's CoM velocity step
Δċ as an arrow from the CoM, and the panel's tables.
"""

from __future__ import annotations

import threading
import time
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np

from velgain_cli import api
from velgain_cli.errors import VelgainError
from velgain_cli.problem import Problem
from velgain_cli.view.contact import contact_drawing
from velgain_cli.view.mapfile import MapFile, default_gain, map_image
from velgain_cli.view.panel import Panel, gains_html, pose_html, ranked
from velgain_cli.view.robot import RobotScene

#: Colours [RGB]: CoM and its plumb line, contact, Δċ arrow.
COM_RGB, CONTACT_RGB, ARROW_RGB = (220, 40, 40), (20, 150, 60), (230, 140, 0)
#: The first view's vertical field of view [rad].
FOV = float(np.radians(50.0))


class Session:
    """The live view of one robot (see the module docstring).

    Args:
        server: the running viser server.
        load: ``(level, balanced) → Problem`` (the CLI's binding, cached here per choice).
        q: the joint values to start from (``-q``), text or numbers.
        mapfile: the ``--map`` file, or None.
    """

    def __init__(self, server: Any, load: Callable[[bool, bool], Problem], q: dict,
                 level: bool, balanced: bool, mapfile: MapFile | None = None) -> None:
        self.server = server
        self._load = load
        self._problems: dict[tuple[bool, bool], Problem] = {}
        self.level, self.balanced = level, balanced
        self.problem = self._bind(level, balanced)
        self.q = dict(q)
        self.lock = threading.Lock()
        self.busy = False
        self.last_ms: float | None = None
        self.where = ""
        self._qpos: np.ndarray = self.problem.model.qpos0.copy()
        first = api.gains(self.problem, self.q)
        self.rec = first.record
        scene = server.scene
        scene.set_up_direction(tuple(float(x) for x in self.problem.frame.up))
        self.robot = RobotScene(scene, self.problem)
        floating = self.problem.mapping.base_pose(self.problem.model.qpos0) is not None
        top = ranked(first.record)
        self.panel = Panel(server.gui, self.problem, first.record["q"], floating, level, balanced,
                           top[0][0] if top else None)
        self._overlays(scene)
        self.map = mapfile
        self.map_node = None
        if mapfile is not None:
            self._map_panel(mapfile)
        for s in self.panel.sliders.values():
            s.on_update(lambda _e: self.changed())
        for box in (self.panel.level, self.panel.balanced):
            if box is not None:
                box.on_update(lambda _e: self.changed())
        if self.panel.selected is not None:
            self.panel.selected.on_update(lambda _e: self.redraw())
        self._show(first)
        self._camera(server, np.asarray(first.record["com"], float))
        if mapfile is not None:
            self.map_geometry.content = self._map_geometry_html()

    def _camera(self, server: Any, com: np.ndarray) -> None:
        """The first view: the robot (and the map panel) from the front-side, the robot about
        two thirds of the height (vertical field of view :data:`FOV`)."""
        fr = self.problem.frame
        up, right = np.asarray(fr.up, float), np.asarray(fr.xhat, float)
        front = np.cross(right, up)
        s = self._size_cached()
        centre = com - (0.5 * s * right if self.map is not None else 0.0)
        far = 3.2 if self.map is not None else 1.6
        side = 0.25 if fr.scalar else 0.8  # a spatial robot from three quarters: every Δċ shows
        eye = centre + far * s * (front + 0.35 * up - side * right) / np.hypot(1.0, side)
        cam = server.initial_camera
        cam.fov = FOV
        cam.position = tuple(float(x) for x in eye)
        cam.look_at = tuple(float(x) for x in centre)
        cam.up = tuple(float(x) for x in up)
        self.camera = {"position": [float(x) for x in eye], "look_at": [float(x) for x in centre],
                       "up": [float(x) for x in up], "fov": FOV}

    # ---- binding and evaluation ---------------------------------------------------------------

    def _bind(self, level: bool, balanced: bool) -> Problem:
        key = (level, balanced)
        if key not in self._problems:
            self._problems[key] = self._load(level, balanced)
        return self._problems[key]

    def changed(self, q: dict | None = None, where: str = "") -> None:
        """Re-evaluate after a change: ``q`` (a map cell) replaces the joint values, else the
        sliders and toggles are read."""
        if self.busy:
            return
        with self.lock:
            t0 = time.perf_counter()
            if q is not None:
                self.q = dict(q)
                self.busy = True
                try:
                    self.panel.set_values(q)
                finally:
                    self.busy = False
            else:
                self.q.update(self.panel.values())
                self.where = ""
            if self.panel.level is not None and self.panel.balanced is not None:
                self.level = bool(self.panel.level.value)
                self.balanced = bool(self.panel.balanced.value)
                self.problem = self._bind(self.level, self.balanced)
            self.where = where or self.where
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")  # limit warnings: the sliders keep to limits
                    res = api.gains(self.problem, self.q)
            except VelgainError as e:
                self.panel.gains.content = f'<div id="vg-gains" style="color:#a00">{e}</div>'
                return
            self.rec = res.record
            self.last_ms = 1e3 * (time.perf_counter() - t0)
            self._show(res)

    def redraw(self) -> None:
        with self.lock:
            self._show(None)

    # ---- drawing ----------------------------------------------------------------------------

    def _overlays(self, scene: Any) -> None:
        r = 0.025 * self._size()
        self.com = scene.add_icosphere("/com", radius=r, color=COM_RGB)
        z = np.zeros((1, 2, 3), np.float32)
        self.plumb = scene.add_line_segments("/com/plumb_line", points=z, colors=COM_RGB,
                                             thickness=2.0, thickness_units="screen")
        self.contact = scene.add_icosphere("/contact", radius=0.8 * r, color=CONTACT_RGB)
        self.feet = scene.add_point_cloud("/contact_points", points=np.zeros((1, 3), np.float32),
                                          colors=CONTACT_RGB, point_size=1.6 * r,
                                          point_shape="circle")
        self.contact_lines = scene.add_line_segments("/contact_shape", points=z,
                                                     colors=CONTACT_RGB, thickness=4.0,
                                                     thickness_units="screen")
        self.arrow = scene.add_arrows("/dc", points=z + 0, colors=ARROW_RGB,
                                      shaft_radius=0.3 * r, head_radius=0.8 * r,
                                      head_length=2.0 * r)
        self.arrow_label = scene.add_label("/dc_label", "", font_screen_scale=0.8)
        self.scene_grid = scene.add_grid("/ground", width=2 * self._size(), height=2 * self._size(),
                                         plane=_plane(self.problem.frame.up))

    def _size(self) -> float:
        import mujoco

        d = mujoco.MjData(self.problem.model)
        mujoco.mj_kinematics(self.problem.model, d)
        pts = d.xpos[1:]
        return float(max(np.ptp(pts, axis=0).max(), 0.2)) if len(pts) else 1.0

    def _show(self, res: Any) -> None:
        rec = self.rec
        qpos = res.qpos if res is not None else self._qpos
        self._qpos = qpos
        self.robot.pose(qpos)
        up = np.asarray(self.problem.frame.up, float)
        com = np.asarray(rec["com"], float)
        contact = com - np.asarray(rec["c"], float)
        ground = com - up * float(np.dot(com - contact, up))
        self.com.position = tuple(com)
        self.plumb.points = np.asarray([[[0, 0, 0], ground - com]], np.float32)
        self.contact.position = tuple(contact)
        segs, feet = contact_drawing(self.problem, self.robot.data, contact, self._size_cached())
        self.contact_lines.points = segs
        self.feet.points = feet
        self._arrow(com, res)
        self.panel.pose.content = pose_html(rec, self.where)
        sel = self.panel.selected.value if self.panel.selected is not None else None
        self.panel.gains.content = gains_html(rec, sel, self.last_ms)

    def _size_cached(self) -> float:
        if not hasattr(self, "_sz"):
            self._sz = self._size()
        return self._sz

    def _arrow(self, com: np.ndarray, res: Any) -> None:
        """Δċ of the selected direction from the CoM, scaled so that the longest of the first
        pose's steps is a third of the robot (the scale is kept, so lengths compare)."""
        if self.panel.selected is None:
            return
        names = list(self.problem.direction_names)
        sel = self.panel.selected.value
        if res is not None:
            self._dc = np.asarray(res.evaluation.result.dc[0], float)  # (3, k)
        dc = self._dc[:, names.index(sel)] if sel in names else np.zeros(3)
        if not hasattr(self, "_scale"):
            top = float(np.nanmax(np.linalg.norm(self._dc, axis=0))) if self._dc.size else 0.0
            self._scale = self._size_cached() / 3 / top if top > 0 and np.isfinite(top) else 1.0
        tip = np.where(np.isfinite(dc), dc, 0.0) * self._scale
        self.arrow.points = np.asarray([[com, com + tip]], np.float32)
        self.arrow_label.position = tuple(float(x) for x in com + tip)
        self.arrow_label.text = f"Δċ({sel}) |{np.linalg.norm(dc):.3g}| m/s per rad/s (×{self._scale:.2g})"

    # ---- the map ----------------------------------------------------------------------------

    def _map_panel(self, mf: MapFile) -> None:
        gui = self.server.gui
        keys = list(mf.gains)
        first = default_gain(mf)
        with gui.add_folder("Map"):
            self.map_gain = gui.add_dropdown("map gain", options=keys, initial_value=first)
            self.map_gui = gui.add_image(map_image(mf.gains[first]), label=None)
            gui.add_markdown(f"x: **{mf.axes[0]}**, y: **{mf.axes[1]}**; black: zero crossing "
                             "(balancing impossible). Click the map in the scene to pose the robot "
                             "at a cell.")
            self.map_geometry = gui.add_html("")
        s = self._size_cached()
        self.map_extent = (1.2 * s, 1.2 * s)
        self.map_node = self.server.scene.add_image(
            "/map", map_image(mf.gains[first]), render_width=self.map_extent[0],
            render_height=self.map_extent[1], position=self._map_origin(), wxyz=self._map_wxyz())
        self.map_node.on_click(self._clicked)
        self.map_gain.on_update(lambda _e: self._map_redraw())

    def _map_geometry_html(self) -> str:
        """The map panel's place in the scene and the first view's camera, as data attributes
        of an empty ``#vg-map`` element (JSON, world frame [m, rad]): scripts and the browser
        test project a cell to the screen without searching for it."""
        import json

        right, up, _ = self._map_frame()
        geo = {"centre": list(self._map_origin()), "right": [float(x) for x in right],
               "up": [float(x) for x in up], "width": self.map_extent[0],
               "height": self.map_extent[1], "camera": self.camera}
        return f"<div id=\"vg-map\" data-geometry='{json.dumps(geo)}'></div>"

    def _map_redraw(self) -> None:
        assert self.map is not None and self.map_node is not None
        img = map_image(self.map.gains[self.map_gain.value])
        self.map_node.image = img
        self.map_gui.image = img

    def _map_frame(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The map panel's right, up and normal axes (world): an upright panel facing the
        default camera, beside the robot."""
        up = np.asarray(self.problem.frame.up, float)
        right = np.asarray(self.problem.frame.xhat, float)
        normal = np.cross(right, up)
        return right, up, normal

    def _map_origin(self) -> tuple[float, ...]:
        right, up, normal = self._map_frame()
        s = self._size_cached()
        return tuple(float(x) for x in (-1.4 * s * right + 0.6 * s * up + 0.5 * s * normal))

    def _map_wxyz(self) -> tuple[float, ...]:
        """viser images lie in their local x–y plane (x right, y up, facing +z)."""
        from scipy.spatial.transform import Rotation

        right, up, normal = self._map_frame()
        R = np.column_stack([right, up, normal])
        x, y, z, w = Rotation.from_matrix(R).as_quat()
        return (float(w), float(x), float(y), float(z))

    def _clicked(self, event: Any) -> None:
        """A click on the map panel: the ray meets the panel's plane at (u, v) → a cell."""
        assert self.map is not None
        right, up, normal = self._map_frame()
        o = np.asarray(event.ray_origin, float)
        d = np.asarray(event.ray_direction, float)
        centre = np.asarray(self._map_origin(), float)
        den = float(np.dot(d, normal))
        if abs(den) < 1e-12:
            return
        p = o + d * (float(np.dot(centre - o, normal)) / den)
        u = float(np.dot(p - centre, right)) / self.map_extent[0] + 0.5
        v = 0.5 - float(np.dot(p - centre, up)) / self.map_extent[1]
        cell = self.map.cell_at(u, v)
        if cell is None:
            return
        i, j = cell
        key = self.map_gain.value
        val = self.map.gains[key][i, j]
        if self.panel.level is not None and self.panel.balanced is not None:
            self.busy = True
            try:
                self.panel.level.value = self.map.level
                self.panel.balanced.value = self.map.balanced
            finally:
                self.busy = False
        self.changed(self.map.cell_q(i, j),
                     f" at map cell ({i}, {j}): {self.map.axes[0]} = {self.map.values[0][i]:.6g}, "
                     f"{self.map.axes[1]} = {self.map.values[1][j]:.6g}; map {key} = {val:.6g}")


def _plane(up: np.ndarray) -> str:
    k = int(np.argmax(np.abs(up)))
    return ("yz", "xz", "xy")[k]
