"""What the finite-element methods (``cutfem``, ``penalty``, ``lagrange``) share as a method of
the Stokes problem (``squirm.method.Method``): the box of their mesh, the mesh the writer stores
fields on, the discretisation a run records, the velocity and pressure fields at the mesh nodes,
and ``eta_app`` from the wall reactions (``fem.walls``)."""

from __future__ import annotations

import numpy as np

from .fluid import FluidOperator
from .solvers import resolved_solver
from .walls import with_wall_stress


class FEMMethod:
    """Base of the finite-element methods: ``fluid`` (the constant operator on the mesh) and
    ``solver_name`` (the ``--solver`` asked for) are set by the method."""

    name: str
    fluid: FluidOperator
    solver_name: str

    @property
    def box(self):
        return self.fluid.smesh.box

    @property
    def mesh(self):
        return self.fluid.smesh

    def parameters(self) -> dict:
        """The mesh size ``h`` (longest edge) and cell size ``dx`` [box units], the unknowns, the
        sparse solver that runs, the element and the viscosity."""
        F = self.fluid
        return {"h": F.smesh.h, "dx": F.smesh.dx, "n_dof": F.n_dof, "solver_backend": resolved_solver(self.solver_name),
                "element_used": F.element, "mu": F.mu}

    def fields(self, solution) -> dict[str, np.ndarray]:
        """Velocity and pressure at the mesh's nodes (periodic copies included)."""
        nm = self.fluid.smesh.node_map
        return {"velocity": solution.u[nm], "pressure": solution.p[nm]}

    def observables(self, solution) -> dict[str, float]:
        """Nothing beyond the common observables: the mesh is the same at every step."""
        return {}

    def check(self, particles) -> None:
        """Nothing: a grid's resolution is checked with the scene (``--grid auto`` chooses it; a
        given grid too coarse for its disks is warned about), not per configuration."""

    def finish(self, solution):
        """``solution`` with what every method reports beside the disks' motion: ``eta_app`` in a
        sheared box (``fem.walls.with_wall_stress``)."""
        return with_wall_stress(solution, self.fluid, self.box)
