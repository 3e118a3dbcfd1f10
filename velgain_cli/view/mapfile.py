"""A map file (``velgain map -o FILE.h5``) as the view shows it: one gain as an image with its
zero crossing, and a cell → the configuration the map computed there.

The gains it offers are the file's 2-D scalars over the two axes: a planar map's
``<direction>/<gain>``; a spatial map's ``G_min/inf``, ``G_min/2``, ``G_min_omega/inf``,
``G_min_omega/2`` and each direction's vector gain by its length, ``|<direction>/<gain>|``. The
first shown (:func:`default_gain`) is a spatial map's G_min (∞-norm) [m], else the first
direction's G_omega.

The configuration of a cell is the file's own: its root attribute ``base_q`` (the joint values the
map's axes varied, written by ``velgain map``) with the two axis joints set to the cell's values,
and the file's ``--level`` / ``--balanced`` choice. A file made for another model (its SHA-256)
or with another spec than the view's, or without ``base_q`` (older files), is refused.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from velgain_cli.errors import InputError
from velgain_cli.problem import Problem

#: Colour of the zero crossing (balancing impossible) in the image [RGB].
ZERO_RGB = (0, 0, 0)


@dataclass(frozen=True)
class MapFile:
    """A 2-D joint map read from its HDF5 file.

    Attributes:
        path: the file.
        axes: the two axis joint names (x, then y).
        values: their values, (nx,) and (ny,) [rad, m].
        gains: ``{name: (nx, ny) array}`` of the scalar gains it holds (see the module
            docstring: ``<direction>/<gain>``, ``|<direction>/<gain>|``, ``G_min/inf``, ...).
        base_q: the map's configuration ``{joint: value}`` (MuJoCo qpos order).
        level, balanced: the map's floating-base choice.
    """

    path: Path
    axes: tuple[str, str]
    values: tuple[np.ndarray, np.ndarray]
    gains: dict[str, np.ndarray]
    base_q: dict
    level: bool
    balanced: bool

    def cell_q(self, i: int, j: int) -> dict:
        """The joint values at cell (i, j): ``base_q`` with the axes at the cell."""
        q = dict(self.base_q)
        q[self.axes[0]] = float(self.values[0][i])
        q[self.axes[1]] = float(self.values[1][j])
        return q

    def cell_at(self, u: float, v: float) -> tuple[int, int] | None:
        """The cell under image coordinates (u right, v down, both 0..1), or None outside. The
        image shows x (first axis) to the right and y (second axis) upwards."""
        if not (0.0 <= u <= 1.0 and 0.0 <= v <= 1.0):
            return None
        nx, ny = len(self.values[0]), len(self.values[1])
        i = min(nx - 1, int(u * nx))
        j = min(ny - 1, int((1.0 - v) * ny))
        return i, j


def read_map(path: Path, problem: Problem) -> MapFile:
    """Read and check a map file against the view's problem (``--map``)."""
    import h5py

    where = f"--map {path}"
    if not path.is_file():
        raise InputError(f"{where}: no such file")
    try:
        f = h5py.File(path, "r")
    except OSError as e:
        raise InputError(f"{where}: not an HDF5 file ({e})") from None
    with f:
        sha = f.attrs.get("model_sha256")
        if sha is None or "axes" not in f or "gains" not in f:
            raise InputError(f"{where}: not a velgain map file (no model_sha256, /axes, /gains)")
        if str(sha) != problem.loaded.sha256:
            raise InputError(f"{where}: made for another model (SHA-256 {str(sha)[:12]}…, the "
                             f"view's {problem.loaded.path.name} is {problem.loaded.sha256[:12]}…)")
        spec = str(f.attrs.get("spec", ""))
        mine = problem.spec.text or "# default spec (no file)"
        if spec != mine:
            raise InputError(f"{where}: made with another spec than the view's (give the map's "
                             "spec with -s)")
        if "base_q" not in f.attrs:
            raise InputError(f"{where}: has no base_q attribute (written by velgain map since "
                             "0.3); make the map again")
        first = next(iter(f["gains"].values()))
        ds0 = next(iter(first.values()))
        axes = [str(a) for a in ds0.attrs.get("axes", [])]
        if len(axes) != 2:
            raise InputError(f"{where}: a map over two axes is needed (this file has "
                             f"{len(axes)}: {', '.join(axes)})")
        names = [str(f["axes"][a].attrs.get("name", a)) for a in axes]
        kinds = [str(f["axes"][a].attrs.get("kind", "joint")) for a in axes]
        if kinds != ["joint", "joint"]:
            raise InputError(f"{where}: its axes must be joints (they are {', '.join(kinds)})")
        values = (np.asarray(f["axes"][axes[0]][()], float), np.asarray(f["axes"][axes[1]][()], float))
        shape = (len(values[0]), len(values[1]))
        gains: dict[str, np.ndarray] = {}
        for group in ("G_min", "G_min_omega"):  # a spatial map's, at the root
            for norm in ("inf", "2"):
                ds = f.get(f"{group}/{norm}")
                if isinstance(ds, h5py.Dataset) and ds.shape == shape:
                    gains[f"{group}/{norm}"] = np.asarray(ds[()], float)
        for key, grp in f["gains"].items():
            direction = str(grp.attrs.get("name", key))
            for gname, ds in grp.items():
                if not (isinstance(ds, h5py.Dataset) and gname.startswith("G_")
                        and ds.shape[:2] == shape):
                    continue
                if ds.ndim == 2:
                    gains[f"{direction}/{gname}"] = np.asarray(ds[()], float)
                elif ds.ndim == 3:  # a spatial robot's vector gain: its length
                    gains[f"|{direction}/{gname}|"] = np.linalg.norm(np.asarray(ds[()], float),
                                                                     axis=-1)
        if not gains:
            raise InputError(f"{where}: holds no gain over its two axes")
        return MapFile(path, (names[0], names[1]), values, gains, json.loads(f.attrs["base_q"]),
                       bool(f.attrs.get("base_level", False)), bool(f.attrs.get("base_balanced", False)))


def default_gain(mf: MapFile) -> str:
    """The gain the view shows first: G_min (∞-norm) of a spatial map, else the first
    direction's G_omega (not the best combination's), else the first the file holds."""
    keys = list(mf.gains)
    prefer = [k for k in keys if k == "G_min/inf"]
    prefer += [k for k in keys if k.endswith("/G_omega") and not k.startswith("best/")]
    return (prefer or keys)[0]


def map_image(a: np.ndarray, pixels: int = 240) -> np.ndarray:
    """An RGB image (H, W, 3) uint8 of one gain (nx, ny): x to the right, y upwards; a diverging
    colour scale symmetric about 0 (blue negative, red positive), grey where undefined, the zero
    crossing (a sign change between neighbouring cells) black. Each cell is a block of pixels."""
    from matplotlib import colormaps

    nx, ny = a.shape
    finite = np.isfinite(a)
    # the 98th percentile of |a|: a singular cell's huge value must not wash out the rest
    lim = float(np.percentile(np.abs(a[finite]), 98)) if finite.any() else 1.0
    lim = lim if lim > 0 and math.isfinite(lim) else 1.0
    rgb = colormaps["RdBu_r"]((np.clip(np.where(finite, a, 0.0) / lim, -1, 1) + 1.0) / 2.0)[..., :3]
    rgb[~finite] = 0.6
    s = np.sign(np.where(finite, a, 0.0))
    zero = np.zeros(a.shape, bool)
    flip_x = (s[1:, :] * s[:-1, :]) < 0
    flip_y = (s[:, 1:] * s[:, :-1]) < 0
    zero[1:, :] |= flip_x
    zero[:, 1:] |= flip_y
    zero |= finite & (a == 0.0)
    rgb[zero] = np.asarray(ZERO_RGB) / 255.0
    img = np.transpose(rgb, (1, 0, 2))[::-1]  # rows: y from the top down; columns: x
    k = max(1, pixels // max(nx, ny))
    img = np.repeat(np.repeat(img, k, axis=0), k, axis=1)
    return (img * 255).round().astype(np.uint8)
