"""The paper's saddle-point method (§4.2, eqs. 15-18) with CG-accelerated Uzawa.

Find ``(u, p)`` on the whole box and multipliers ``lambda_i`` on each circle with::

    2 mu (D u, D w) - (p, div w) - (q, div u) - sum_i <lambda_i, R_i(w)>_{∂B_i} = 0
    <mu_i, R_i(u - u_s)>_{∂B_i} = 0        for all multipliers mu_i,

``R_i(w) = w - wbar - omegabar e_z x r`` the trace minus its rigid part (mean
translation and rotation on the circle).  The Stokes operator ``A`` does not
depend on the configuration: it is factored once per run.  Each step solves the
Schur complement ``S lambda = B A^-1 B^T lambda = g - B A^-1 b0`` by conjugate
gradients (one solve with the factorisation per iteration), warm-started from the
previous step's multipliers.  Velocities by eqs. (4)-(5): the mean and the mean
rotation of the trace on the circle.

Multipliers: P1 in the polar angle on ``M_i = ceil(2 pi R / (3 dx))`` nodes
attached to the particle.  Spacing three cells: with two (the usual rule of
thumb) the multiplier picks up high-frequency modes at some resolutions (docs/accuracy.md
"Accuracy"); the velocities hardly depend on it.
Traces use exact arcs (``arcs.circle_quadrature``); for the mini element the
condensed bubbles enter the trace through ``u_b = Kbb^-1 (f_b - Kbr u_r)``.
"""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp

from ..geometry import Particles
from ..squirmer import slip
from . import mini, p2
from .arcs import circle_quadrature
from .fluid import FluidOperator
from .method import FEMMethod
from .solution import FlowSolution
from .solvers import make_solver


class LagrangeMethod(FEMMethod):
    name = "lagrange"

    def __init__(self, fluid: FluidOperator, spacing: float = 3.0, tol: float = 1e-10, max_iter: int = 1000,
                 n_gauss: int = 4, solver: str = "auto"):
        self.fluid = fluid
        self.spacing = spacing
        self.tol, self.max_iter, self.n_gauss = tol, max_iter, n_gauss
        F = fluid
        A, b0 = F.apply_constraints(F.data, np.zeros(F.n_dof))
        self.b0 = b0
        self.solver_name = solver
        self.solver = make_solver(solver, F.indptr, F.indices, F.n_dof)
        self.solver.factorize(A)  # once per run
        self.free = ~F.is_constrained
        self._lam_prev = None
        self.iterations = []

    def n_multipliers(self, R: float) -> int:
        return max(8, int(np.ceil(2 * np.pi * R / (self.spacing * self.fluid.smesh.dx))))

    # -- trace operator ------------------------------------------------------
    def _trace(self, a):
        """Sparse trace matrix (2 nq, n_dof): rows (point, component) -> u(x_q)."""
        F = self.fluid
        nq = len(a.w)
        et = F.smesh.etype[a.elem]
        if F.element == "p2":
            phi, _, _ = p2.basis_at(a.lam, F.G[a.elem])  # (nq, 12, 2)
            loc = np.zeros((nq, 2, 15))
            loc[:, :, :12] = np.swapaxes(phi, 1, 2)
        else:
            phi, _, _ = mini.basis_at(a.lam, F.G[a.elem])  # (nq, 8, 2)
            loc = np.zeros((nq, 2, 9))
            loc[:, :, :6] = np.swapaxes(phi[:, :6], 1, 2)
            b = 27 * a.lam.prod(axis=1)
            # bubble (bx, by) = -Kbb^-1 Kbr u_r on an element without load
            loc -= b[:, None, None] * np.einsum("eij,ejk->eik", F.Kbb_inv_loc[et], F.Kbr_loc[et])
        rows = np.repeat(np.arange(2 * nq).reshape(nq, 2), loc.shape[2], axis=1).reshape(nq, 2, -1)
        cols = np.broadcast_to(F.edofs[a.elem][:, None, :], loc.shape)
        return sp.csr_matrix((loc.ravel(), (rows.ravel(), cols.ravel())), shape=(2 * nq, F.n_dof))

    def _constraint(self, particles: Particles):
        """B (2 sum M_i, n_dof), its load g, and what the velocities need."""
        F = self.fluid
        R = particles.R
        blocks, loads, parts = [], [], []
        for i, c in enumerate(particles.x):
            a = circle_quadrature(F.smesh, F.V, F.G, c, R, self.n_gauss)
            nq = len(a.w)
            Phi = self._trace(a)
            L = a.w.sum()
            # rigid part: wbar = sum w u / L, omegabar = sum w (r x u) / (L R^2)
            C = np.zeros((3, 2 * nq))
            C[0, 0::2] = a.w / L
            C[1, 1::2] = a.w / L
            C[2, 0::2] = -a.w * a.r[:, 1] / (L * R**2)
            C[2, 1::2] = a.w * a.r[:, 0] / (L * R**2)
            E = np.zeros((2 * nq, 3))  # rigid modes at the points
            E[0::2, 0] = 1.0
            E[1::2, 1] = 1.0
            E[0::2, 2] = -a.r[:, 1]
            E[1::2, 2] = a.r[:, 0]
            M = self.n_multipliers(R)
            s = np.mod(a.phi - particles.theta[i], 2 * np.pi) / (2 * np.pi) * M
            j0 = np.floor(s).astype(np.int64) % M
            t = s - np.floor(s)
            Psi = np.zeros((nq, M))
            Psi[np.arange(nq), j0] = 1 - t
            Psi[np.arange(nq), (j0 + 1) % M] += t
            # vector multipliers: (mu_x, mu_y) per node, interleaved like the points
            PsiW = np.kron(Psi * a.w[:, None], np.eye(2))  # (2 nq, 2 M)
            CPhi = sp.csr_matrix(C) @ Phi  # (3, n_dof)
            B = sp.csr_matrix(PsiW.T) @ Phi - sp.csr_matrix(PsiW.T @ E) @ CPhi
            us = slip(a.phi, particles.theta[i], particles.alpha[i], particles.beta[i]).reshape(-1)
            g = PsiW.T @ (us - E @ (C @ us))
            blocks.append(B)
            loads.append(g)
            parts.append((Phi, C, us))
        return blocks, loads, parts

    # -- solve ---------------------------------------------------------------
    def solve(self, particles: Particles) -> FlowSolution:
        F = self.fluid
        tm = {}
        t0 = time.perf_counter()
        n = len(particles)
        blocks, loads, parts = self._constraint(particles)
        B = sp.vstack(blocks).tocsr() if blocks else sp.csr_matrix((0, F.n_dof))
        g = np.concatenate(loads) if loads else np.zeros(0)
        B0 = B @ sp.diags(self.free.astype(float))  # no force on constrained DOFs
        B0T = B0.T.tocsr()
        tm["assembly"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        solve = self.solver.solve
        x0 = solve(self.b0)
        rhs = g - B @ x0
        lam = self._lam_prev if self._lam_prev is not None and len(self._lam_prev) == len(g) else np.zeros(len(g))
        # CG on S lam = rhs, S = B0 A^-1 B0^T (symmetric positive semidefinite)
        def S(y):
            return B0 @ solve(B0T @ y)

        # on S (lam / c) = rhs / c, c the power of two nearest max|rhs| (an exact scaling, found
        # without squaring): its dot products stay of order 1 however small or large the slip (at
        # alpha = 1e-151 they underflowed to 0)
        peak = float(np.abs(rhs).max()) if len(rhs) else 0.0
        c = 2.0 ** np.round(np.log2(peak)) if peak > 0 else 1.0
        rhs_c = rhs / c
        lam = lam / c
        r = rhs_c - S(lam)
        d = r.copy()
        rr = r @ r
        norm = max(np.linalg.norm(rhs_c), 1e-300)
        it = 0
        while np.sqrt(rr) > self.tol * norm and it < self.max_iter:
            Sd = S(d)
            alpha = rr / (d @ Sd)
            lam += alpha * d
            r -= alpha * Sd
            rr_new = r @ r
            d = r + (rr_new / rr) * d
            rr = rr_new
            it += 1
        lam = lam * c
        self._lam_prev = lam.copy()
        self.iterations.append(it)
        x = x0 + solve(B0T @ lam)
        tm["solve"] = time.perf_counter() - t0
        tm["cg_iterations"] = it

        t0 = time.perf_counter()
        nv = F.nv
        u = np.stack([x[:nv], x[nv:2 * nv]], axis=1)
        p = x[2 * nv:].copy()
        v = np.zeros((n, 2))
        omega = np.zeros(n)
        u_b = None
        if F.element == "mini":
            u_b = -np.einsum("eij,ejk,ek->ei", F.Kbb_inv_loc[F.smesh.etype], F.Kbr_loc[F.smesh.etype], x[F.edofs])
        shift = F.mean_velocity(x, u_b) if F.constraints.gauge_velocity else np.zeros(2)
        u -= shift
        p -= (F.node_mass @ p) / F.smesh.box.area
        for i, (Phi, C, us) in enumerate(parts):
            rig = C @ (Phi @ x - us)  # eqs. (4)-(5): mean and mean rotation of u - u_s
            v[i] = rig[:2] - shift
            omega[i] = rig[2]
        tm["velocities"] = time.perf_counter() - t0
        residual = float(np.sqrt(rr) / norm)
        reaction = F.matrix(F.data) @ x  # wall rows: no multiplier acts there, no load
        sol = self.finish(FlowSolution(u, u_b, p, v, omega, np.zeros(n), residual, reaction, tm))
        sol.multipliers = np.split(lam, np.cumsum([len(gl) for gl in loads])[:-1]) if loads else []
        return sol
