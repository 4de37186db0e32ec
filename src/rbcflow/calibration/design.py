"""The coarse design of a calibration: where in the parameters' log cube the first runs go.

A full grid of ``levels`` points per parameter (at 3: the corners, the edges' middles and the
centre) while it has at most ``max_points`` points; beyond that the cube's corners and centre
and a scrambled Sobol sequence (scipy.stats.qmc) up to ``max_points``. Both are deterministic
for one seed, so a rerun asks for the same points (resume). Coordinates are in the unit cube of
rbcflow.calibration.parameters.Space.
"""

from __future__ import annotations

import itertools

import numpy as np


def grid_design(dim: int, levels: int) -> np.ndarray:
    """Every combination of ``levels`` equally spaced values in [0, 1] per dimension."""
    axis = np.linspace(0.0, 1.0, levels)
    return np.array(list(itertools.product(axis, repeat=dim)), dtype=float)


def sobol_design(dim: int, points: int, seed: int) -> np.ndarray:
    """The 2^dim corners, the centre, and scrambled Sobol points to ``points`` in all."""
    from scipy.stats import qmc

    corners = grid_design(dim, 2)
    fixed = np.vstack([corners, np.full((1, dim), 0.5)])
    extra = max(0, points - len(fixed))
    if extra == 0:
        return fixed
    sampler = qmc.Sobol(d=dim, scramble=True, seed=seed)
    m = int(np.ceil(np.log2(max(extra, 2))))
    fill = sampler.random_base2(m)[:extra]
    return np.vstack([fixed, fill])


def design(dim: int, levels: int, max_points: int, seed: int) -> np.ndarray:
    """The design's points, shape (n, dim), in the unit cube."""
    if levels**dim <= max_points:
        return grid_design(dim, levels)
    return sobol_design(dim, max_points, seed)
