import functools

import numpy as np
import pytest

from squirm.fem.fluid import FluidOperator
from squirm.fem.mesh import structured_mesh
from squirm.fem.penalty import PenaltyMethod
from squirm.geometry import Box, Particles


@functools.lru_cache(maxsize=16)
def fluid(grid: int, periodic=(True, True), wall_speed=(0.0, 0.0), pattern="diagonal") -> FluidOperator:
    return FluidOperator(structured_mesh(Box(1.0, 1.0, periodic, wall_speed), grid, pattern))


def penalty(grid, eps=1e-3, rule="subcell", **kw) -> PenaltyMethod:
    return PenaltyMethod(fluid(grid, **kw), eps=eps, rule=rule)


def one(x=(0.5, 0.5), theta=0.0, alpha=1.0, R=0.05) -> Particles:
    return Particles([x], theta, alpha, R)


def body_frame(v, theta):
    """(speed along theta, transverse) of velocity v (2,)."""
    e = np.array([np.cos(theta), np.sin(theta)])
    return float(v @ e), float(v @ np.array([-e[1], e[0]]))


@pytest.fixture
def rng():
    return np.random.default_rng(1234)


def cutfem(grid, element="p2", periodic=(True, True), wall_speed=(0.0, 0.0), pattern="diagonal"):
    from squirm.fem.cutfem import CutFEMMethod

    return CutFEMMethod(fluid_el(grid, element, periodic, wall_speed, pattern))


@functools.lru_cache(maxsize=16)
def fluid_el(grid, element, periodic=(True, True), wall_speed=(0.0, 0.0), pattern="diagonal") -> FluidOperator:
    return FluidOperator(structured_mesh(Box(1.0, 1.0, periodic, wall_speed), grid, pattern), element=element)


def richardson(coarse, fine, ratio, order=2.0):
    """Extrapolation of two values on grids with spacing ratio ``ratio`` (> 1)."""
    r = ratio**order
    return fine + (fine - coarse) / (r - 1)
