"""The compiled step's iteration matrix (step.s5_newton): its Schur-complement factors solve S x = r
exactly, and the refresh rule (the excess sub-iterations of a reused matrix weighed against the price of
a refresh) changes how often S is formed, never what a step converges to."""
import dataclasses

import numpy as np
import pytest

from cases import case
from strainbeam_ros.core import solvers
from strainbeam_ros.core.integrators import generalized_alpha as ga
from strainbeam_ros.core.step import s5_newton


@pytest.mark.parametrize("m, N, blocks", [(30, 6, 5), (12, 3, 4), (20, 1, 0)])
def test_the_factors_solve_the_block_system_as_a_dense_solve_does(m, N, blocks):
    rng = np.random.default_rng(m + N)
    n = m + N * blocks
    S = rng.standard_normal((n, n)) + 4 * np.sqrt(n) * np.eye(n)
    for k in range(blocks):  # D block-diagonal by strip, as Eq. 14 makes it
        for j in range(blocks):
            if j != k:
                S[m + k * N:m + (k + 1) * N, m + j * N:m + (j + 1) * N] = 0.0
    F = np.zeros((n, n))
    s5_newton.factor(S, m, N, F)
    for _ in range(3):
        r = rng.standard_normal(n)
        x = np.empty(n)
        s5_newton.solve(F, m, N, r, x)
        assert np.linalg.norm(S @ x - r) <= 1e-12 * np.linalg.norm(r)


def _formed(c, params, steps):
    """(steps whose iteration matrix was formed in them, the strains of every step) over `steps` steps."""
    system, _, _ = solvers.build_system(c)
    s = solvers.initial(system, c)
    formed, q = 0, []
    for _ in range(steps):
        s, _ = ga.step(system, s, c.transient.dt, params, None)
        formed += s.tangent is None or s.tangent.state[1] == 0
        q.append(s.q.copy())
    return formed, np.array(q), system


def test_a_dearer_refresh_forms_the_matrix_less_often_and_converges_to_the_same_motion():
    c = case("cantilever_1m")
    base = ga.AlphaParams.of(c.transient)
    cheap = dataclasses.replace(base, refresh_cost_per_column=0.0, refresh_cost_quadratic=0.0)
    dear = dataclasses.replace(base, refresh_cost_per_column=1e9)
    n_cheap, q_cheap, system = _formed(c, cheap, 150)
    n_default, q_default, _ = _formed(c, base, 150)
    n_dear, q_dear, _ = _formed(c, dear, 150)
    assert n_dear == 1  # only the first step's (150 steps are below tangent_max_age)
    assert n_dear <= n_default < n_cheap
    assert ga._tangent(system, base).state[5] == pytest.approx(0.1 * system.nq + 3e-4 * system.nq ** 2)
    # the matrix sets the convergence rate only: every run follows the same strains to the tolerance's level
    scale = np.abs(q_dear).max()
    for q in (q_cheap, q_default):
        assert np.abs(q - q_dear).max() <= 1e-4 * scale
