"""Cut finite elements with Nitsche's method: the fluid only outside the disks.

Unknowns: the velocity and pressure (Taylor-Hood P2/P1, or the mini element,
whose cut elements carry no bubble) on the elements that meet the fluid
``Omega_f = Omega minus the disks``, and the rigid velocities ``V_i = (v_i, omega_i)``.  With ``U_i(x) = v_i + omega_i e_z x r``,
``n`` the normal of ``Omega_f`` on ``Gamma_i`` (into the particle) and the slip
``u_s``, find ``(u, p, V)`` such that for all ``(w, q, W)``::

    2 mu (D u, D w)_f - (p, div w)_f - (q, div u)_f
      - <2 mu D(u) n - p n, w - W_i>_Gamma - <2 mu D(w) n - q n, u - U_i>_Gamma
      + (gamma_N mu / h) <u - U_i, w - W_i>_Gamma
      + gamma_u mu sum_F (h int_F [d_n u].[d_n w] + h^3 int_F [d_nn u].[d_nn w] (P2))
      - (gamma_p h^3 / mu) sum_F int_F [d_n p][d_n q]
    = - <2 mu D(w) n - q n, u_s>_Gamma + (gamma_N mu / h) <u_s, w - W_i>_Gamma

(symmetric Nitsche; Burman & Hansbo 2014 for Stokes).  The test functions ``W``
make the particles force- and torque-free (paper eq. 3): the consistency term
``-<sigma n, w - W>`` is the integration by parts of eq. (2) with
``int_Gamma sigma n . W = 0``.  The ghost penalties act on the faces of cut
elements and keep the system well conditioned however the circle cuts the grid.
Volume integrals over ``T ∩ Omega_f`` are ``int_T - int_{T∩B_h}`` (sub-cell rule of
``cutcell.py``, ``B_h`` the disk bounded by the zero level of the linearly
interpolated distance on sub-triangles of size dx/4); interface integrals are on
that same boundary ``Gamma_h`` (``arcs.segment_quadrature``), so the discrete
divergence theorem holds exactly and the constants stay in the kernel (the
gauge pins then do not perturb the flow).
"""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp

from ..geometry import Particles
from ..squirmer import slip
from .arcs import segment_quadrature
from .cutcell import disk_quadrature
from . import mini, p2
from .faces import GAUSS2, interior_faces, p1_jumps, p2_jumps
from .fluid import R_IDX, FluidOperator, local_saddle
from .penalty import FlowSolution
from .solvers import make_solver

P1 = np.array([0, 1, 2, 3, 4, 5])  # P1 velocity DOFs in the 8-vector


class CutFEMMethod:
    """Nitsche cut-FEM solver (see module docstring)."""

    name = "cutfem"

    # Nitsche and ghost-penalty parameters (gamma_n, gamma_u, gamma_p), chosen by measurement
    # (README "Accuracy"): for P2, ghost penalties of 0.1 stiffen the narrow gap of a close
    # pair by 2-3 %, 0.01 leaves it converged to 0.05 % at R/dx = 5; the mini element needs
    # gamma_u = 0.1 to stay stable on small cuts.
    DEFAULTS = {"p2": (20.0, 0.01, 0.01), "mini": (20.0, 0.1, 0.1)}

    def __init__(self, fluid: FluidOperator, gamma_n: float | None = None, gamma_u: float | None = None,
                 gamma_p: float | None = None, m: int = 4, n_gauss: int = 3, solver: str = "auto",
                 bubble_stab: bool = True):
        self.fluid = fluid
        d = self.DEFAULTS[fluid.element]
        self.gamma_n = d[0] if gamma_n is None else gamma_n
        self.gamma_u = d[1] if gamma_u is None else gamma_u
        self.gamma_p = d[2] if gamma_p is None else gamma_p
        self.m, self.n_gauss = m, n_gauss
        self.bubble_stab = bubble_stab
        self.h = fluid.smesh.dx
        self.p2 = fluid.element == "p2"
        self.basis_at = p2.basis_at if self.p2 else mini.basis_at
        self.vel_loc = np.arange(12) if self.p2 else P1  # velocity DOFs kept on cut elements
        self.faces = interior_faces(fluid.smesh)
        red_t = fluid.smesh.node_map[fluid.smesh.t].T
        self.p_stencil = p1_jumps(self.faces, fluid.G, red_t)
        if self.p2:
            self.u_stencil = p2_jumps(self.faces, fluid.G, fluid.edofs[:, :6])
        else:
            self.u_stencil = self.p_stencil
        # positions of the scalar velocity nodes (vertices, then P2 edge midpoints)
        xr = np.zeros((fluid.nr, 2))
        xr[fluid.smesh.node_map] = fluid.smesh.p.T
        if self.p2:
            en = fluid.edge_nodes
            d = fluid.smesh.box.minimum_image(xr[en[:, 1]] - xr[en[:, 0]])
            xr = np.vstack([xr, xr[en[:, 0]] + 0.5 * d])
        self.node_x = xr
        self.solver_name = solver
        self.solver = None
        self._pattern = None

    # -- geometry ----------------------------------------------------------
    def _cut_geometry(self, particles: Particles):
        F = self.fluid
        R = particles.R
        disks, arcs = [], []
        inside, cut = [], []
        for i, c in enumerate(particles.x):
            q = disk_quadrature(F.smesh, F.V, F.area, c, R, "subcell", self.m)
            a = segment_quadrature(q, F.V, F.G, self.n_gauss)
            disks.append(q)
            arcs.append(a)
            inside.append(q.inside)
            cut.append(q.cut)
        inside = np.unique(np.concatenate(inside)) if inside else np.zeros(0, dtype=np.int64)
        cut = np.unique(np.concatenate(cut)) if cut else np.zeros(0, dtype=np.int64)
        return disks, arcs, inside, cut

    # -- assembly ----------------------------------------------------------
    def _fluid_part_of_cut_elements(self, disks, cut, pointwise: bool = False):
        """Local fluid matrices of cut elements over ``T ∩ Omega_f`` = ``int_T - int_{T∩B_h}``.

        ``int_{T∩B_h} 2 mu D(phi_k):D(phi_l)`` and ``int_{T∩B_h} psi_a div phi_k`` from the
        quadrature points of ``T ∩ B_h``.  For P2 the strain and divergence of every basis
        function are linear in the barycentric coordinates, ``D(lam) = sum_a lam_a D(e_a)``,
        so both integrals need only the element moments ``M_ab = sum_q w_q lam_a lam_b``:
        ``A_kl = 2 mu sum_ab M_ab D_k(e_a):D_l(e_b)``, ``B_ak = sum_b M_ab div_k(e_b)`` (exact,
        and 5-10x cheaper than the per-point products; ``pointwise=True`` forces the latter,
        which the mini element's quadratic bubble gradients always need).
        """
        F = self.fluid
        mu = F.mu
        et = F.smesh.etype[cut]
        K = F.K_loc[et].copy()
        elem = np.concatenate([q.elem for q in disks]) if disks else np.zeros(0, dtype=np.int64)
        if not elem.size:
            return K
        lam = np.concatenate([q.lam for q in disks])
        w = np.concatenate([q.w for q in disks])
        sel = np.isin(elem, cut)
        elem, lam, w = elem[sel], lam[sel], w[sel]
        order = np.argsort(elem, kind="stable")
        elem, lam, w = elem[order], lam[order], w[order]
        start = np.concatenate([[0], np.nonzero(np.diff(elem))[0] + 1])  # the points of each element
        el = elem[start]
        if self.p2 and not pointwise:
            M = np.add.reduceat(np.einsum("qa,qb->qab", w[:, None] * lam, lam), start, axis=0)  # (ne, 3, 3)
            ne = len(el)
            _, Dv, divv = self.basis_at(np.tile(np.eye(3), (ne, 1)), np.repeat(F.G[el], 3, axis=0))
            Dv = Dv.reshape(ne, 3, *Dv.shape[1:])  # (ne, vertex, dof, 3)
            divv = divv.reshape(ne, 3, -1)
            A = 2 * mu * np.einsum("eab,eaki,ebli->ekl", M, Dv, Dv, optimize=True)
            B = np.einsum("eab,ebk->eak", M, divv)
        else:
            _, D, div = self.basis_at(lam, F.G[elem])
            wD = D * w[:, None, None]
            A = 2 * mu * np.add.reduceat(np.einsum("qki,qli->qkl", wD, D), start, axis=0)
            B = np.add.reduceat(np.einsum("q,qa,qk->qak", w, lam, div), start, axis=0)
        K[np.searchsorted(cut, el)] -= local_saddle(A, B)
        return K

    def _nitsche(self, particles: Particles, arcs, n_fluid: int):
        """COO triplets of the interface terms and their load."""
        F = self.fluid
        mu, h, gN = F.mu, self.h, self.gamma_n
        rows, cols, vals = [], [], []
        rhs_idx, rhs_val = [], []
        for i, a in enumerate(arcs):
            if len(a.w) == 0:
                continue
            phi, D, _ = self.basis_at(a.lam, F.G[a.elem])
            n = a.normal  # normal of Omega_f on the discrete interface, into the particle
            # (D(phi) n): D stored as (xx, yy, sqrt2 xy)
            Dxy = D[:, :, 2] / np.sqrt(2.0)
            Dn = np.stack([D[:, :, 0] * n[:, None, 0] + Dxy * n[:, None, 1],
                           Dxy * n[:, None, 0] + D[:, :, 1] * n[:, None, 1]], axis=-1)  # (nq, 8, 2)
            nq = len(a.w)
            # local DOFs: velocity (6 P1 or 12 P2), 3 pressure, 3 rigid
            kv = len(self.vel_loc)
            nl = kv + 6
            T = np.zeros((nq, nl, 2))
            S = np.zeros((nq, nl, 2))
            T[:, :kv] = phi[:, self.vel_loc]
            S[:, :kv] = 2 * mu * Dn[:, self.vel_loc]
            S[:, kv:kv + 3] = -a.lam[:, :, None] * n[:, None, :]
            T[:, kv + 3, 0] = -1.0
            T[:, kv + 4, 1] = -1.0
            T[:, kv + 5, 0] = a.r[:, 1]  # -(e_z x r) = -(-r_y, r_x)
            T[:, kv + 5, 1] = -a.r[:, 0]
            w = a.w
            Tt = T.transpose(0, 2, 1)
            ST = S @ Tt  # batched matmul (BLAS), several times faster than the equivalent einsum
            M = (gN * mu / h) * (T @ Tt) - ST - ST.transpose(0, 2, 1)
            M *= w[:, None, None]
            # the slip at the radial projection, made tangential to the discrete interface
            # so that int_Gamma_h u_s . n = 0 (the discrete problem stays compatible)
            us = slip(a.phi, particles.theta[i], particles.alpha[i])
            tang = np.stack([-n[:, 1], n[:, 0]], axis=1)
            us = np.einsum("qd,qd->q", us, tang)[:, None] * tang
            f = (-np.einsum("qki,qi->qk", S, us) + (gN * mu / h) * np.einsum("qki,qi->qk", T, us)) * w[:, None]
            # sum the points of each element first: one local matrix per cut element
            order = np.argsort(a.elem, kind="stable")
            el = a.elem[order]
            start = np.concatenate([[0], np.nonzero(np.diff(el))[0] + 1])
            M = np.add.reduceat(M[order], start, axis=0)
            f = np.add.reduceat(f[order], start, axis=0)
            el = el[start]
            g = np.concatenate([F.edofs[el], np.broadcast_to(n_fluid + 3 * i + np.arange(3), (len(el), 3))], axis=1)
            rows.append(np.repeat(g, nl, axis=1).ravel())
            cols.append(np.tile(g, (1, nl)).ravel())
            vals.append(M.reshape(-1))
            rhs_idx.append(g.ravel())
            rhs_val.append(f.ravel())
        cat = lambda lst, dt=float: np.concatenate(lst) if lst else np.zeros(0, dtype=dt)  # noqa: E731
        return cat(rows, np.int64), cat(cols, np.int64), cat(vals), cat(rhs_idx, np.int64), cat(rhs_val)

    def _ghost(self, cut, inside):
        """COO triplets of the velocity and pressure ghost penalties on faces of cut elements."""
        F, fc = self.fluid, self.faces
        mu, h = F.mu, self.h
        fid = fc.touching(cut)
        if inside.size:
            bad = np.isin(fc.elems[fid], inside).any(axis=1)
            fid = fid[~bad]
        L = fc.length[fid]
        nv = F.nv
        rows, cols, vals = [], [], []

        def add(nodes, M, offsets, scale):
            k = nodes.shape[1]
            for off in offsets:
                g = nodes + off
                rows.append(np.repeat(g, k, axis=1).ravel())
                cols.append(np.tile(g, (1, k)).ravel())
                vals.append(scale * M.reshape(-1))

        pn, pc = self.p_stencil
        cp = pc[fid]
        add(pn[fid], np.einsum("fk,fl->fkl", cp, cp) * L[:, None, None], [2 * nv], -self.gamma_p * h**3 / mu)
        if self.p2:
            un, c1, c2 = self.u_stencil
            _, gw = GAUSS2
            M = np.einsum("g,fgk,fgl->fkl", gw, c1[fid], c1[fid]) * h
            M += h**3 * np.einsum("fk,fl->fkl", c2[fid], c2[fid])
            add(un[fid], M * L[:, None, None], [0, nv], self.gamma_u * mu)
        else:
            add(pn[fid], np.einsum("fk,fl->fkl", cp, cp) * L[:, None, None], [0, nv], self.gamma_u * mu * h)
        return np.concatenate(rows), np.concatenate(cols), np.concatenate(vals)

    # -- solve -------------------------------------------------------------
    def solve(self, particles: Particles) -> FlowSolution:
        F = self.fluid
        tm = {}
        t0 = time.perf_counter()
        n = len(particles)
        nf = F.n_dof
        N = nf + 3 * n
        disks, arcs, inside, cut = self._cut_geometry(particles)
        tm["quadrature"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        et = F.smesh.etype
        Kcut = self._fluid_part_of_cut_elements(disks, cut)
        if self.p2:
            Ccut = Kcut
        else:
            Ccut = Kcut[:, R_IDX[:, None], R_IDX]  # no bubble on cut elements ...
            if self.bubble_stab:  # ... but the pressure stabilisation its condensation gives on the whole element
                Ccut = Ccut + (F.C_loc[et[cut]] - F.K_loc[et[cut]][:, R_IDX[:, None], R_IDX])
        elems = np.concatenate([inside, cut])
        delta = np.concatenate([-F.C_loc[et[inside]], Ccut - F.C_loc[et[cut]]])
        data = F.data + F.scatter(elems, delta)
        A = sp.csr_matrix((data, F.indices, F.indptr), shape=(nf, nf))
        r1, c1, v1, ri, rv = self._nitsche(particles, arcs, nf)
        r2, c2, v2 = self._ghost(cut, inside)
        extra = sp.coo_matrix((np.concatenate([v1, v2]), (np.concatenate([r1, r2]), np.concatenate([c1, c2]))),
                              shape=(N, N)).tocsr()
        A = (sp.block_diag([A, sp.csr_matrix((3 * n, 3 * n))], format="csr") + extra).tocsr()
        b = np.bincount(ri, weights=rv, minlength=N).astype(float)
        # constraints: walls, inactive DOFs, gauge pins at active nodes
        active_el = np.ones(F.smesh.n_elements, dtype=bool)
        active_el[inside] = False
        nr, nv = F.nr, F.nv
        kv = len(self.vel_loc) // 2
        act_v = np.zeros(nv, dtype=bool)  # scalar velocity nodes of active elements
        act_v[F.edofs[active_el, :kv].ravel()] = True
        act_node = np.zeros(nr, dtype=bool)  # pressure (vertex) nodes
        act_node[F.edofs[active_el, -3:].ravel() - 2 * nv] = True
        # an active vertex away from cut elements, for the pins
        clean = act_node.copy()
        clean[F.edofs[cut, -3:].ravel() - 2 * nv] = False
        pin = int(np.argmax(clean)) if clean.any() else int(np.argmax(act_node))
        cons = F.constraints
        fixed = list(cons.dofs[cons.dofs < 2 * nv]) if not cons.gauge_velocity else []
        fixed_vals = list(cons.values[cons.dofs < 2 * nv]) if not cons.gauge_velocity else []
        if cons.gauge_velocity:
            fixed += [pin, nv + pin]
            fixed_vals += [0.0, 0.0]
        fixed += [2 * nv + pin]
        fixed_vals += [0.0]
        inact = np.nonzero(~act_v)[0]
        inact_p = np.nonzero(~act_node)[0]
        fixed = np.concatenate([np.array(fixed, dtype=np.int64), inact, nv + inact, 2 * nv + inact_p])
        fixed_vals = np.concatenate([np.array(fixed_vals), np.zeros(2 * len(inact) + len(inact_p))])
        fixed, first = np.unique(fixed, return_index=True)
        fixed_vals = fixed_vals[first]
        g = np.zeros(N)
        g[fixed] = fixed_vals
        full_A, full_b = A, b
        b = b - A @ g
        keep = np.ones(N)
        keep[fixed] = 0.0
        Dk = sp.diags(keep)
        A = (Dk @ A @ Dk + sp.diags(1.0 - keep)).tocsr()
        A.sort_indices()
        b[fixed] = fixed_vals
        tm["assembly"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        if self.solver is None or self._pattern is None or not (
                self._pattern[0].shape == A.indptr.shape and np.array_equal(self._pattern[0], A.indptr)
                and np.array_equal(self._pattern[1], A.indices)):
            self.solver = make_solver(self.solver_name, A.indptr, A.indices, N)
            self._pattern = (A.indptr.copy(), A.indices.copy())
        self.solver.factorize(A.data)
        tm["factorize"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        x = self.solver.solve(b)
        tm["solve"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        residual = float(np.linalg.norm(A @ x - b) / max(np.linalg.norm(b), 1e-300))
        reaction = (full_A @ x - full_b)[:nf]
        if self.p2:
            u_b = None
        else:
            u_b = -np.einsum("eij,ejk,ek->ei", F.Kbb_inv_loc[et], F.Kbr_loc[et], x[F.edofs])
            u_b[elems] = 0.0
        u = np.stack([x[:nv], x[nv:2 * nv]], axis=1)
        p = x[2 * nv:nf].copy()
        V = x[nf:].reshape(n, 3) if n else np.zeros((0, 3))
        v, omega = V[:, :2].copy(), V[:, 2].copy()
        if F.constraints.gauge_velocity:
            # interiors move as v_i + omega_i x r + u_theta, of mean v_i; their areas are the
            # quadrature's, so that fluid + interiors measure exactly |Omega| and a constant
            # shift of the solution is removed exactly
            areas = np.array([q.w.sum() for q in disks])
            mean = self._fluid_integral(u, u_b, disks, active_el, cut)
            mean = (mean + areas @ v) / F.smesh.box.area
            u -= mean
            v -= mean
        p -= self._fluid_mean_pressure(p, disks, active_el, cut)
        self._fill_interiors(u, particles, v, omega, disks)
        tm["velocities"] = time.perf_counter() - t0
        err = np.zeros(n)  # the squirming constraint is exact in the unknowns
        sol = FlowSolution(u, u_b, p, v, omega, err, residual, reaction, tm)
        sol.active_nodes = act_node
        return sol

    def _fill_interiors(self, u, particles, v, omega, disks):
        """Nodal velocities inside the disks set to the particle's motion ``v + omega e_z x r + u_theta``
        (the values there are not part of the fluid solution; this is what output shows).
        Only the nodes of the elements each disk covers or cuts are candidates."""
        from ..squirmer import u_theta

        F = self.fluid
        kv = len(self.vel_loc) // 2
        box = F.smesh.box
        for i, (c, q) in enumerate(zip(particles.x, disks)):
            cand = np.unique(F.edofs[np.concatenate([q.inside, q.cut]), :kv])
            r = box.minimum_image(self.node_x[cand] - c)
            inside = np.einsum("kd,kd->k", r, r) < particles.R**2
            k, rk = cand[inside], r[inside]
            u[k] = v[i] + omega[i] * np.stack([-rk[:, 1], rk[:, 0]], axis=1) + u_theta(
                rk, np.zeros(2), particles.theta[i], particles.alpha[i], particles.R)

    def _fluid_mean_pressure(self, p, disks, active_el, cut):
        """Mean of the P1 pressure over ``Omega_f`` (the pressure gauge)."""
        F = self.fluid
        red = F.smesh.node_map[F.smesh.t].T
        el = np.nonzero(active_el)[0]
        tot = (F.area[el] / 3) @ p[red[el]].sum(axis=1)
        vol = F.area[el].sum()
        for q in disks:
            sel = np.isin(q.elem, cut)
            tot -= q.w[sel] @ np.einsum("qk,qk->q", q.lam[sel], p[red[q.elem[sel]]])
            vol -= q.w[sel].sum()
        return tot / vol

    def _fluid_integral(self, u, u_b, disks, active_el, cut):
        """``int_{Omega_f} u_h``: whole active elements minus the disk parts of cut ones."""
        F = self.fluid
        kv = len(self.vel_loc) // 2
        sd = F.edofs[:, :kv]  # scalar velocity DOFs of each element
        el = np.nonzero(active_el)[0]
        if self.p2:  # int_T N_a = 0, int_T N_ab = |T|/3
            tot = np.array([(F.area[el] / 3) @ u[sd[el, 3:], d].sum(axis=1) for d in range(2)])
        else:
            tot = np.array([(F.area[el] / 3) @ u[sd[el], d].sum(axis=1) for d in range(2)])
            tot += 0.45 * (F.area @ u_b)
        for q in disks:
            sel = np.isin(q.elem, cut)
            if not sel.any():
                continue
            e, lam, w = q.elem[sel], q.lam[sel], q.w[sel]
            phi, _, _ = self.basis_at(lam, F.G[e])
            U = np.concatenate([u[sd[e], 0], u[sd[e], 1]], axis=1)
            uq = np.einsum("qkd,qk->qd", phi[:, self.vel_loc], U)
            tot -= w @ uq
        return tot
