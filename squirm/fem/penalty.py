"""The paper's penalty method (eq. 14) on the fixed grid.

Find ``(u, p)`` with, for all ``(v, q)``::

    2 mu int_Omega D(u):D(v) + (1/eps) int_B D(u - u_theta):D(v) - int_Omega p div v = 0
    int_Omega q div u = 0

The fluid part is constant (``FluidOperator``); per step only the particle term
on the elements inside or cut by a disk is computed (cut-cell quadrature,
``cutcell.py``), condensed with the bubbles, and added to the fixed pattern.
Particle velocities by eqs. (19)-(20)::

    v_i = (1/|B_i|) int_{B_i} (u - u_theta),
    omega_i = int_{B_i} r x (u - u_theta) / int_{B_i} |r|^2,   r = x - x_i.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..geometry import Particles
from ..squirmer import D_u_theta, u_theta
from .cutcell import disk_quadrature
from .fluid import FluidOperator, condense
from .mini import basis_at, N_VEL
from .solvers import make_solver

EPS_RANGE = (1e-10, 1e-1)


@dataclass
class FlowSolution:
    """One solve: nodal P1 velocity ``u`` (nr, 2), bubbles ``u_b`` (ne, 2), pressure
    ``p`` (nr,), particle velocities ``v`` (n, 2), ``omega`` (n,), the constraint
    error ``int_B |D(u - u_theta)|^2`` per particle, and the solve's residual."""

    u: np.ndarray
    u_b: np.ndarray
    p: np.ndarray
    v: np.ndarray
    omega: np.ndarray
    constraint_error: np.ndarray
    residual: float
    reaction: np.ndarray | None = None  # residual K u - f of every fluid row before the constraints (n_dof)
    timings: dict = field(default_factory=dict)


@dataclass
class _Points:
    """All quadrature points of all particles for one configuration."""

    pid: np.ndarray
    elem: np.ndarray
    lam: np.ndarray
    w: np.ndarray
    r: np.ndarray  # x - x_i (true offset, image-aware)
    Dth: np.ndarray  # D(u_theta) at the points, dot representation (nq, 3)
    uth: np.ndarray  # u_theta at the points (nq, 2)


class PenaltyMethod:
    """Penalty fictitious-domain solver (see module docstring)."""

    name = "penalty"

    def __init__(self, fluid: FluidOperator, eps: float = 1e-3, rule: str = "subcell", m: int = 4,
                 solver: str = "auto"):
        if fluid.element != "mini":
            raise ValueError("the penalty method is implemented for the mini element")
        self.fluid = fluid
        self.eps = float(eps)
        self.rule = rule
        self.m = int(m)
        F = fluid
        self.solver = make_solver(solver, F.indptr, F.indices, F.n_dof)

    # -- quadrature --------------------------------------------------------
    def points(self, particles: Particles) -> _Points:
        F = self.fluid
        out = {k: [] for k in ("pid", "elem", "lam", "w", "r", "Dth", "uth")}
        R = particles.R
        for i, (c, th, al) in enumerate(zip(particles.x, particles.theta, particles.alpha)):
            q = disk_quadrature(F.smesh, F.V, F.area, c, R, self.rule, self.m)
            r = q.x - q.centre
            zero = np.zeros(2)
            out["pid"].append(np.full(len(q.w), i))
            out["elem"].append(q.elem)
            out["lam"].append(q.lam)
            out["w"].append(q.w)
            out["r"].append(r)
            d = D_u_theta(r, zero, th, al, R)
            out["Dth"].append(np.stack([d[:, 0], d[:, 1], np.sqrt(2.0) * d[:, 2]], axis=1))
            out["uth"].append(u_theta(r, zero, th, al, R))
        cat = {k: np.concatenate(v) if v else None for k, v in out.items()}
        if cat["pid"] is None:
            z = np.zeros(0)
            return _Points(z.astype(int), z.astype(int), np.zeros((0, 3)), z, np.zeros((0, 2)), np.zeros((0, 3)),
                           np.zeros((0, 2)))
        return _Points(**cat)

    # -- particle term -----------------------------------------------------
    def particle_term(self, pts: _Points, chunk: int = 200_000):
        """Per touched element: the penalty matrix ``(1/eps) int_{B∩T} D(phi_k):D(phi_l)``
        (8x8) and load ``(1/eps) int_{B∩T} D(u_theta):D(phi_k)`` (8)."""
        F = self.fluid
        elems, inv = np.unique(pts.elem, return_inverse=True)
        M = np.zeros((len(elems), N_VEL, N_VEL))
        f = np.zeros((len(elems), N_VEL))
        for s in range(0, len(pts.w), chunk):
            sl = slice(s, s + chunk)
            _, D, _ = basis_at(pts.lam[sl], F.G[pts.elem[sl]])
            wD = D * pts.w[sl, None, None]
            Mq = np.einsum("qki,qli->qkl", wD, D).reshape(len(wD), -1)
            fq = np.einsum("qki,qi->qk", wD, pts.Dth[sl])
            idx = inv[sl]
            M += np.stack([np.bincount(idx, weights=Mq[:, j], minlength=len(elems)) for j in range(N_VEL * N_VEL)],
                          axis=1).reshape(-1, N_VEL, N_VEL)
            f += np.stack([np.bincount(idx, weights=fq[:, j], minlength=len(elems)) for j in range(N_VEL)], axis=1)
        return elems, M / self.eps, f / self.eps

    # -- solve -------------------------------------------------------------
    def solve(self, particles: Particles) -> FlowSolution:
        import time

        F = self.fluid
        tm = {}
        t0 = time.perf_counter()
        pts = self.points(particles)
        tm["quadrature"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        elems, M, f = self.particle_term(pts)
        et = F.smesh.etype[elems]
        K = F.K_loc[et].copy()
        K[:, :N_VEL, :N_VEL] += M
        f11 = np.zeros((len(elems), 11))
        f11[:, :N_VEL] = f
        C, fc, Kbb_inv, Kbr = condense(K, f11)
        data = F.data + F.scatter(elems, C - F.C_loc[et])
        rhs = np.bincount(F.edofs[elems].ravel(), weights=fc.ravel(), minlength=F.n_dof).astype(float)
        A, b = F.apply_constraints(data, rhs)
        tm["assembly"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        self.solver.factorize(A)
        tm["factorize"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        x = self.solver.solve(b)
        tm["solve"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        Amat = F.matrix(A)
        residual = float(np.linalg.norm(Amat @ x - b) / max(np.linalg.norm(b), 1e-300))
        full = F.matrix(data) @ x - rhs
        reaction = full
        # bubbles: fluid elements from the shape class, touched ones from their own blocks
        xr = x[F.edofs]  # (ne, 9)
        et_all = F.smesh.etype
        u_b = -np.einsum("eij,ejk,ek->ei", F.Kbb_inv_loc[et_all], F.Kbr_loc[et_all], xr)
        u_b[elems] = np.einsum("eij,ej->ei", Kbb_inv, f11[:, [6, 7]] - np.einsum("eij,ej->ei", Kbr, xr[elems]))
        nr = F.nr
        u = np.stack([x[:nr], x[nr:2 * nr]], axis=1)
        p = x[2 * nr:].copy()
        if F.constraints.gauge_velocity:
            u -= F.mean_velocity(x, u_b)
        p -= (F.node_mass @ p) / F.smesh.box.area
        v, omega, err = self.particle_velocities(particles, pts, u, u_b)
        tm["velocities"] = time.perf_counter() - t0
        return FlowSolution(u, u_b, p, v, omega, err, residual, reaction, tm)

    def local_values(self, u: np.ndarray, u_b: np.ndarray, elem: np.ndarray) -> np.ndarray:
        """The 8 local velocity DOF values of elements ``elem``: (n, 8)."""
        F = self.fluid
        red = F.edofs[elem, :3]
        return np.concatenate([u[red, 0], u[red, 1], u_b[elem]], axis=1)

    def particle_velocities(self, particles: Particles, pts: _Points, u, u_b):
        """Eqs. (19)-(20) and the constraint error, from the quadrature points."""
        F = self.fluid
        n = len(particles)
        v = np.zeros((n, 2))
        omega = np.zeros(n)
        err = np.zeros(n)
        if len(pts.w) == 0:
            return v, omega, err
        U = self.local_values(u, u_b, pts.elem)
        phi, D, _ = basis_at(pts.lam, F.G[pts.elem])
        uq = np.einsum("qkd,qk->qd", phi, U) - pts.uth
        Dq = np.einsum("qki,qk->qi", D, U) - pts.Dth
        w = pts.w
        area = np.bincount(pts.pid, weights=w, minlength=n)
        J = np.bincount(pts.pid, weights=w * np.einsum("qd,qd->q", pts.r, pts.r), minlength=n)
        for d in range(2):
            v[:, d] = np.bincount(pts.pid, weights=w * uq[:, d], minlength=n) / area
        cross = pts.r[:, 0] * uq[:, 1] - pts.r[:, 1] * uq[:, 0]
        omega = np.bincount(pts.pid, weights=w * cross, minlength=n) / J
        err = np.bincount(pts.pid, weights=w * np.einsum("qi,qi->q", Dq, Dq), minlength=n)
        return v, omega, err
