"""Dynamics from MuJoCo for many configurations per call (:class:`BatchDynamics`).

The robot is rebuilt from the compiled model's arrays K times side by side in one model
(:class:`~velgain_cli.dynamics.copies.MultiCopyModel`), each copy hung from the world by three
fictitious world-axis slides (the paper's Method III, Eq. 9). One ``mj_kinematics`` /
``mj_comPos`` / ``mj_crb`` pass then gives K inertia matrices, and the slides' rows of them are
``m J`` — the CoM Jacobian times the mass — so no Jacobian call is needed. A robot whose root
already has a free joint uses that joint's translations instead. For a mapping with a velocity
map G, :meth:`BatchDynamics.compute_theta` gives H_θ = GᵀHG and H0 G directly, from only the
rows and columns of H that G touches (the dense H of every point is never formed). The copy
count K is chosen from the number of points of the run (:func:`copies_for`). The copies carry
no armature, so that the slides' (or free joint's) rows stay exactly ``m J``; armature is added
to H (or to H G) afterwards (:class:`~velgain_cli.dynamics.armature.Armature`).

Also the models' shared :class:`BatchDynamics` (:func:`shared_batch`) and the mappings' body
frames and joint axes at N configurations (:func:`kinematics`), which pick the cheapest route.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from velgain_cli.dynamics.armature import Armature
from velgain_cli.dynamics.chains import Kinematics, _chain_plan, chain_kinematics
from velgain_cli.dynamics.copies import MultiCopyModel, _span
from velgain_cli.dynamics.cost import (
    BATCH_OVERHEAD,
    KERNEL_COST,
    compile_cost,
    copies_for,
    copy_size,
)
from velgain_cli.dynamics.gather import _symmetrize, gather_map

_SHARED: dict[tuple[int, int], tuple[mujoco.MjModel, BatchDynamics]] = {}


@dataclass(frozen=True, eq=False)
class ThetaParts:
    """What :meth:`BatchDynamics.gather_theta` read from MuJoCo for
    :meth:`~BatchDynamics.finish_theta` (a pipelined run does the two in different threads):
    the configurations, G's rows ``rows`` (N or broadcast, r, nθ), where the slides are among
    the rows wanted, the CoMs (before :meth:`~BatchDynamics._place`), and either the gathered
    blocks H[need, rows] (N, m, r) or H G by ``mj_mulM`` (N, m, nθ)."""

    qpos: np.ndarray
    Gr: np.ndarray
    rows: np.ndarray
    at_slides: slice | np.ndarray
    com: np.ndarray
    blk: np.ndarray | None
    HG: np.ndarray | None


def shared_batch(model: mujoco.MjModel, root: int, points: int | None = None) -> BatchDynamics:
    """One :class:`BatchDynamics` per (model, root), shared by a problem and its mapping (the
    multi-copy model is compiled once).

    Args:
        points: the number of configurations the coming run evaluates (sets the copy count,
            :func:`copies_for`); an existing model is rebuilt with more copies only when the
            compile pays for itself on those points.
    """
    key = (id(model), int(root))
    hit = _SHARED.get(key)
    if hit is not None and hit[0] is model:
        bd = hit[1]
        if points is None:
            return bd
        nv_c, nb_c = copy_size(model, root)
        K = copies_for(nv_c, nb_c, points)
        saved = points * BATCH_OVERHEAD * (1.0 / bd.K - 1.0 / K)
        if K <= bd.K or compile_cost(nv_c, nb_c, K) >= saved:
            return bd
        bdyn = BatchDynamics(model, root, copies=K)
    else:
        if len(_SHARED) > 16:
            _SHARED.clear()
        bdyn = BatchDynamics(model, root, points=points)
    _SHARED[key] = (model, bdyn)
    return bdyn


_POINT_DATA: dict[int, tuple[mujoco.MjModel, mujoco.MjData]] = {}
#: up to this many points, :func:`kinematics` runs on the user's model (no multi-copy model to
#: compile for a single configuration)
FEW_POINTS = 16


def kinematics(model: mujoco.MjModel, root: int, qpos: np.ndarray, bodies=(),
               joints=()) -> Kinematics:
    """Body frames and joint anchors and axes (:class:`Kinematics`, no ``cdof``) at N
    configurations: for many points along the chains from the world to the requested bodies
    and joints in numpy (:func:`chain_kinematics`, MuJoCo's ``mj_kinematics`` step for step,
    vectorised over the points), else batched through :func:`shared_batch` (or once it
    exists), one ``mj_kinematics`` per point on the user's model for a few."""
    if qpos.shape[0] > FEW_POINTS:
        chain = _chain_plan(model, bodies, joints)
        if chain is not None:
            return chain_kinematics(model, qpos, bodies, joints, chain)
    hit = _SHARED.get((id(model), int(root)))
    if qpos.shape[0] > FEW_POINTS or (hit is not None and hit[0] is model):
        return shared_batch(model, root).kinematics(qpos, bodies, joints)
    pd = _POINT_DATA.get(id(model))
    if pd is None or pd[0] is not model:
        if len(_POINT_DATA) > 16:
            _POINT_DATA.clear()
        pd = (model, mujoco.MjData(model))
        _POINT_DATA[id(model)] = pd
    d = pd[1]
    b, j = [int(x) for x in bodies], [int(x) for x in joints]
    N = qpos.shape[0]
    xpos, xmat = np.empty((N, len(b), 3)), np.empty((N, len(b), 9))
    xanchor, xaxis = np.empty((N, len(j), 3)), np.empty((N, len(j), 3))
    for i in range(N):
        d.qpos[:] = qpos[i]
        mujoco.mj_kinematics(model, d)
        xpos[i], xmat[i] = d.xpos[b], d.xmat[b]
        xanchor[i], xaxis[i] = d.xanchor[j], d.xaxis[j]
    return Kinematics(xpos, xmat.reshape(N, len(b), 3, 3), xanchor, xaxis, None, None)


class BatchDynamics(MultiCopyModel):
    """H, CoM and ``m J`` for many configurations per MuJoCo call (see module docstring)."""

    def __init__(self, model: mujoco.MjModel, root: int, copies: int | None = None,
                 threads: int | None = None, points: int | None = None) -> None:
        nv_c, nbody_c = copy_size(model, root)
        super().__init__(model, root, int(copies) if copies else copies_for(nv_c, nbody_c, points))
        self.mass = float(model.body_subtreemass[root])
        # a root welded to the world through other bodies (a base link, a held cart): the copies
        # hang from the world as the root hangs from its parent; their CoM and H0 rows are moved
        # by the parent's world pose
        self.welded = int(model.body_parentid[root]) != 0
        self._pose_data = mujoco.MjData(model)
        anc, b = [], int(model.body_parentid[root])
        while b != 0:
            anc.append(b)
            b = int(model.body_parentid[b])
        self._ground_moves = any(model.body_jntnum[a] > 0 for a in anc)
        self.armature = Armature(model, self.dofs)
        self.threads = threads or 1
        self._datas = [mujoco.MjData(self.batch_model) for _ in range(self.threads)]
        self._idx_flat: np.ndarray | None = None  # the dense gather map, built on first use
        self._idx_blocks: dict[tuple, np.ndarray] = {}

    def kernel(self, nth: int, n_rows: int | None = None) -> str:
        """How :meth:`compute_theta` forms H G for nθ columns of which ``n_rows`` robot rows
        are not zero (default all): ``"block"`` (each batch's blocks of H over those rows,
        then one product) or ``"mulm"`` (``mj_mulM`` per column), whichever the cost model of
        :data:`KERNEL_COST` finds cheaper for this copy's size and sparsity."""
        r = len(self.dofs) if n_rows is None else n_rows
        m = r + (0 if self.free_root else 3)  # the rows wanted: those of G and the slides'
        nnz = self.batch_model.nC // self.K
        c = KERNEL_COST
        block = c["matrix"] + m * r * (c["gather"] + nth * c["flop"])
        return "block" if block <= c["mulm"] * nth * nnz else "mulm"

    def _block_map(self, need: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """Index map (K·len(need)·len(cols),) of the blocks H[need, cols] (copy dofs) of all
        copies into [0, d.M...] (see :meth:`_gather_map`), kept for the last few row sets."""
        key = (need.tobytes(), cols.tobytes())
        hit = self._idx_blocks.get(key)
        if hit is None:
            n = self.nv_c
            full = self._gather_map().reshape(self.K, n, n)
            hit = np.ascontiguousarray(full[:, need[:, None], cols[None, :]]).reshape(-1)
            if len(self._idx_blocks) > 8:
                self._idx_blocks.clear()
            self._idx_blocks[key] = hit
        return hit

    def _gather_map(self) -> np.ndarray:
        """Index map (K·n·n,) of the dense H blocks of all copies into [0, d.M...]
        (:func:`~velgain_cli.dynamics.gather.gather_map`), built on first use."""
        if self._idx_flat is None:
            self._idx_flat = gather_map(self.batch_model, self.nv_c, self.K)
        return self._idx_flat

    def _batches(self, run, N: int, *args) -> None:
        """``run(data, starts, *args)`` over the batches of K points (split between threads)."""
        starts = list(range(0, N, self.K))
        if self.threads > 1 and len(starts) > 1:
            chunks = np.array_split(np.array(starts), self.threads)
            from concurrent.futures import ThreadPoolExecutor

            with ThreadPoolExecutor(self.threads) as ex:
                futs = [ex.submit(run, d, c, *args)
                        for d, c in zip(self._datas, chunks) if len(c)]
                for f in futs:
                    f.result()
        else:
            run(self._datas[0], starts, *args)

    def compute(self, qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """H (N, nr, nr), CoM (N, 3), and the slides' rows ``H0 = m J`` (N, 3, nr).

        Args:
            qpos: (N, nq) full model configurations.
        """
        N = qpos.shape[0]
        n, off = self.nv_c, self.off
        qr = qpos[:, _span(self.qidx)]
        Hc = np.empty((N, n, n))
        com = np.empty((N, 3))
        self._batches(self._run_take, N, qr, Hc, com, self._gather_map())
        if self.free_root:
            H0 = Hc[:, 0:3, :].copy()
            H = Hc
        else:
            H0 = Hc[:, 0:3, off:]
            H = np.ascontiguousarray(Hc[:, off:, off:])
        com, H0 = self._place(qpos, com, H0)
        self.armature.add(qpos, H)
        return H, com, H0

    def compute_theta(self, qpos: np.ndarray, G: np.ndarray, kernel: str | None = None
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """H_θ = GᵀHG (N, nθ, nθ), CoM (N, 3) and J_θ = H0 G (N, 3, nθ) for a velocity map G
        (N, nr, nθ), without the dense H of the chunk: batch by batch, H G of the K copies
        (the slides' entries of G zero), whose slides' rows (a free root's translation rows)
        are H0 G. Only the robot rows where G is not zero anywhere in the chunk matter (H_θ =
        G_rᵀ (H G)_r), so only those rows and columns of H are formed. The armature is added to
        H G (see :meth:`Armature.add_projected`). Equal to ``Mapping.theta`` of
        :meth:`compute` up to round-off. :meth:`gather_theta` then :meth:`finish_theta`.

        Args:
            qpos: (N, nq) full model configurations.
            G: (N, nr, nθ) the mapping's velocity map at them; one map broadcast over the
                points (a zero stride, ``np.broadcast_to``) is read once (its rows, H_θ =
                G₀ᵀ (H G)).
            kernel: ``"block"`` or ``"mulm"`` (default: :meth:`kernel`'s choice).
        """
        return self.finish_theta(self.gather_theta(qpos, G, kernel))

    def gather_theta(self, qpos: np.ndarray, G: np.ndarray, kernel: str | None = None
                     ) -> ThetaParts:
        """The MuJoCo part of :meth:`compute_theta`: the passes, and each batch's block of H
        over the wanted rows and G's rows gathered into the chunk's array (``"block"``: one
        take per batch; the products are :meth:`finish_theta`'s) or H G by ``mj_mulM``."""
        N, nth = qpos.shape[0], G.shape[2]
        n, off, K = self.nv_c, self.off, self.K
        one = N > 0 and G.strides[0] == 0  # the same G at every point
        # the robot rows G moves (NaN counts), and the copy rows wanted: the slides' and those
        nr = G.shape[1]
        rows = np.flatnonzero(np.any(G[0] != 0, axis=1)) if one else \
            np.flatnonzero(np.any(G.reshape(N, -1) != 0, axis=0).reshape(nr, nth).any(axis=1))
        slides = [0, 1, 2]  # copy dofs: the fictitious slides, or a free root's translation
        # G's rows first (H G over them is a view), then the slides not among them
        wanted = (off + rows).tolist()
        need = np.array(wanted + [s for s in slides if s not in wanted], np.intp)
        pos = {int(v): i for i, v in enumerate(need)}
        at_slides = _span(np.array([pos[s] for s in slides]))
        if one:
            G0 = np.ascontiguousarray(G[0, rows])  # (r, nθ)
            Gr = np.broadcast_to(G0, (N,) + G0.shape)
        else:
            Gr = np.ascontiguousarray(G if len(rows) == nr else np.take(G, rows, axis=1))
        com = np.empty((N, 3))
        qr = qpos[:, _span(self.qidx)]
        kernel = kernel or self.kernel(nth, len(rows))
        if kernel == "mulm":
            nb = -(-N // K)
            # column j of point i at V[j, i, off:]; each batch of K points is one contiguous vector
            V = np.zeros((nth, nb * K, n))
            V[:, :N, off:] = np.moveaxis(G, 2, 0)
            R = np.empty((nth, nb * K, n))
            self._batches(self._run_mulm, N, qr, V.reshape(nth, nb, K * n),
                          R.reshape(nth, nb, K * n), com)
            HG = np.moveaxis(R[:, :N, need], 0, 2)  # (N, len(need), nθ)
            return ThetaParts(qpos, Gr, rows, at_slides, com, None, HG)
        blk = np.empty((N, len(need), len(rows)))
        self._batches(self._run_take, N, qr, blk, com, self._block_map(need, off + rows))
        return ThetaParts(qpos, Gr, rows, at_slides, com, blk, None)

    def finish_theta(self, parts: ThetaParts) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`compute_theta` from what :meth:`gather_theta` read: H G over the wanted rows
        (one stacked product over the chunk), J_θ, the armature, H_θ."""
        qpos, Gr, rows, com = parts.qpos, parts.Gr, parts.rows, parts.com
        one = Gr.shape[0] > 0 and Gr.strides[0] == 0
        if parts.blk is not None:
            # (stacked products of tiny matrices, not one large 2-D one: BLAS would start
            # threads for it, which then spin against the rest of the work)
            HG = np.matmul(parts.blk, Gr[:1] if one else Gr)
        else:
            assert parts.HG is not None
            HG = parts.HG
        # the slides' rows before the armature: exactly m J G (a free root's translations are
        # rows of G, which the armature changes: a copy)
        slide_rows = HG[:, parts.at_slides, :]
        com, Jth = self._place(qpos, com, slide_rows.copy() if self.free_root else slide_rows)
        HGr = HG[:, :len(rows), :]  # (H G) over the rows of G (a view: the armature goes into HG)
        self.armature.add_projected(qpos, Gr, HGr, rows)
        Hth = (Gr[0].T if one else np.swapaxes(Gr, 1, 2)) @ HGr
        _symmetrize(Hth)  # symmetric exactly (H is)
        return Hth, com, Jth

    def _place(self, qpos: np.ndarray, com: np.ndarray, rows: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
        """CoM (N, 3) and slide rows (N, 3, ·) in the world: a welded root's copies hang as the
        root hangs from its parent, so both are turned (and the CoM moved) by its pose."""
        if self.free_root or not self.welded:
            return com, rows
        R, p = self._root_pose(qpos)
        return np.einsum("nij,nj->ni", R, com) + p, np.einsum("nij,njk->nik", R, rows)

    def _root_pose(self, qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World rotation (N, 3, 3) and position (N, 3) of a welded root's parent at each
        configuration (computed once when no joint lies between it and the world)."""
        m, d, N = self.model, self._pose_data, qpos.shape[0]
        rows = range(N) if self._ground_moves else range(1)
        R, p = np.empty((len(rows), 3, 3)), np.empty((len(rows), 3))
        for i in rows:
            d.qpos[:] = qpos[i]
            mujoco.mj_kinematics(m, d)
            parent = int(m.body_parentid[self.root])
            R[i] = d.xmat[parent].reshape(3, 3)
            p[i] = d.xpos[parent]
        if not self._ground_moves:
            R, p = np.broadcast_to(R, (N, 3, 3)), np.broadcast_to(p, (N, 3))
        return R, p

    def _passes(self, d: mujoco.MjData, starts, qr):
        """For each batch at ``starts``: its rows' configurations into the copies, then
        ``mj_kinematics``, ``mj_comPos`` and ``mj_crb`` on the multi-copy model; yields
        (start, stop, copies used) with ``d`` holding that batch."""
        bm, K, off = self.batch_model, self.K, self.off
        qp = d.qpos.reshape(K, self.nq_c)
        qp[:, :off] = 0.0
        N = qr.shape[0]
        kin, compos, crb = mujoco.mj_kinematics, mujoco.mj_comPos, mujoco.mj_crb
        for s in starts:
            e = min(N, s + K)
            qp[:e - s, off:] = qr[s:e]
            kin(bm, d)
            compos(bm, d)
            crb(bm, d)
            yield s, e, e - s

    def _com_index(self) -> np.ndarray:
        """(K·3,) indices of the copies' root subtree CoMs in ``subtree_com`` flattened."""
        idx = self.__dict__.get("_com_idx")
        if idx is None:
            idx = (3 * self._roots[:, None] + np.arange(3)[None, :]).reshape(-1)
            self._com_idx = idx
        return idx

    def _run_mulm(self, d: mujoco.MjData, starts, qr, V, R, com) -> None:
        """M v per θ column for the batches at ``starts``: V, R (nθ, batches, K·nv_c)."""
        bm, nth = self.batch_model, V.shape[0]
        sc, ci = d.subtree_com.reshape(-1), self._com_index()
        for s, e, k in self._passes(d, starts, qr):
            b = s // self.K
            for j in range(nth):
                mujoco.mj_mulM(bm, d, R[j, b], V[j, b])
            np.take(sc, ci[:3 * k], out=com[s:e].reshape(-1), mode="clip")

    def _run_take(self, d: mujoco.MjData, starts, qr, out, com, idx) -> None:
        """Each batch's entries of H (``idx``, :meth:`_block_map`) gathered in one take straight
        into the chunk's ``out`` rows, and its CoMs."""
        nn = out[0].size
        Mext = np.zeros(self.batch_model.nC + 1)
        M, sc, ci = d.M, d.subtree_com.reshape(-1), self._com_index()  # views, fetched once
        for s, e, k in self._passes(d, starts, qr):
            Mext[1:] = M
            np.take(Mext, idx[:k * nn], out=out[s:e].reshape(-1), mode="clip")
            np.take(sc, ci[:3 * k], out=com[s:e].reshape(-1), mode="clip")
