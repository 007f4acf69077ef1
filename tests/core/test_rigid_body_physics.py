"""The free body against rigid-body mechanics written out here: a torque-free spin about a
non-principal axis from a rolled and pitched attitude (Euler's equations, integrated by scipy;
angular momentum in G and energy conserved) and free fall of a rotated beam at g in world axes.

Rotations elsewhere in the suite start from identity about one axis, where the order of the
quaternion update (body vs spatial rate) and the direction gravity is rotated in do not show."""
import dataclasses

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from cases import case
from strainbeam_ros.core import solvers
from strainbeam_ros.core.model import BodyInitial
from strainbeam_ros.core.rigid_body import advance_pose, quat_multiply, quat_to_matrix

# a 6 m free beam (two 3 m members from the mid-span B origin), nearly rigid, with section inertias
# chosen so that the body's three principal moments differ
SECTION = "structure.sections.isotropic"
RIGID = [f"{SECTION}.stiffness.{k}=5e5" for k in ("flat_bending", "edge_bending", "torsion")] + [
    f"{SECTION}.inertia.torsion=0.05", f"{SECTION}.inertia.flat_bending=0.02", f"{SECTION}.inertia.edge_bending=0.05",
    "structure.members.0.elements=2", "structure.members.1.elements=2"]
M_PER_L, L = 0.1, 6.0
# inertia about the B origin: rod along B_x (m L^3 / 12 about y and z) plus the section inertias
I_B = np.diag([0.05 * L, 0.02 * L + M_PER_L * L**3 / 12, 0.05 * L + M_PER_L * L**3 / 12])


def _attitude(roll, pitch):
    """B -> G quaternion (w, x, y, z): rolled about the forward axis B_y, then pitched about B_x."""
    q_roll = np.array([np.cos(roll / 2), 0.0, np.sin(roll / 2), 0.0])
    q_pitch = np.array([np.cos(pitch / 2), np.sin(pitch / 2), 0.0, 0.0])
    return quat_multiply(q_roll, q_pitch)


def _euler_reference(I, w0, q0, t_end):
    """Torque-free Euler equations I w' = -w x I w with q' = 1/2 q (0, w) (body rates)."""
    def f(t, y):
        w, (qw, qx, qy, qz) = y[:3], y[3:]
        wd = np.linalg.solve(I, -np.cross(w, I @ w))
        ox, oy, oz = w
        qd = 0.5 * np.array([-qx * ox - qy * oy - qz * oz, qw * ox + qy * oz - qz * oy,
                             qw * oy - qx * oz + qz * ox, qw * oz + qx * oy - qy * ox])
        return np.concatenate([wd, qd])
    return solve_ivp(f, (0.0, t_end), np.concatenate([w0, q0]), rtol=1e-11, atol=1e-12, dense_output=True).sol


def test_advance_pose_follows_euler_precession_from_a_rolled_attitude():
    """The pose update alone, fed the exact body rates of a torque-free asymmetric body."""
    q0 = _attitude(0.7, -0.4)
    w0 = np.array([2.0, 0.5, 1.0])
    ref = _euler_reference(I_B, w0, q0, 1.0)
    dt, zeta, P = 1e-3, q0.copy(), np.zeros(3)
    v_B = np.array([0.0, 1.0, 0.0])
    for i in range(1000):
        w_a, w_b = ref(i * dt)[:3], ref((i + 1) * dt)[:3]
        zeta, P = advance_pose(zeta, P, np.concatenate([v_B, w_a]), np.concatenate([v_B, w_b]), dt)
    C, C_ref = quat_to_matrix(zeta), quat_to_matrix(ref(1.0)[3:])
    assert np.abs(C - C_ref).max() < 1e-5
    # angular momentum in G is what torque-free motion conserves
    h0 = quat_to_matrix(q0) @ I_B @ w0
    np.testing.assert_allclose(C @ I_B @ ref(1.0)[:3], h0, rtol=0, atol=1e-5 * np.linalg.norm(h0))  # measured 3e-7


@pytest.fixture(scope="module")
def spin_run():
    base = case("free_beam_6m", *RIGID)
    q0 = _attitude(0.6, 0.3)
    w0 = (2.0, 0.5, 1.0)  # not along a principal axis
    c = dataclasses.replace(base, point_loads=(), body=BodyInitial(angular_velocity=w0, orientation=tuple(q0)),
                            transient=dataclasses.replace(base.transient, duration=1.0, dt=0.005))
    system, _, _ = solvers.build_system(c)
    states = []
    r = solvers.simulate(c, system, record_nodes=False,
                         on_step=lambda s, info: states.append((s.t, s.u[3:6].copy(), s.pose.zeta.copy())))
    assert r.error is None
    return q0, np.array(w0), states, r


def test_torque_free_beam_spins_as_eulers_equations_say(spin_run):
    q0, w0, states, _ = spin_run
    ref = _euler_reference(I_B, w0, q0, 1.0)
    for t, w, zeta in states[::20]:
        y = ref(t)
        np.testing.assert_allclose(w, y[:3], atol=1e-3 * np.linalg.norm(w0))  # measured 2e-5
        assert np.abs(quat_to_matrix(zeta) - quat_to_matrix(y[3:])).max() < 1e-4  # measured 1.4e-5
    # the body rate precesses a lot over the run: the test sees the non-principal spin
    assert np.linalg.norm(states[-1][1] - w0) > 0.5


def test_torque_free_spin_conserves_world_angular_momentum_and_energy(spin_run):
    _, w0, states, r = spin_run
    h = np.array([quat_to_matrix(z) @ I_B @ w for _, w, z in states])
    np.testing.assert_allclose(h, np.broadcast_to(h[0], h.shape), atol=1e-3 * np.linalg.norm(h[0]))
    E = np.array(r.energy)
    assert E[0] == pytest.approx(0.5 * w0 @ I_B @ w0, rel=1e-9)
    assert np.abs(E - E[0]).max() < 1e-3 * E[0]


@pytest.mark.parametrize("roll,pitch", [(0.5, 0.3), (-1.2, 0.8)])
def test_rotated_free_beam_falls_at_g_in_world_axes_without_deforming(roll, pitch):
    g = np.array([0.0, 0.0, -9.81])
    base = case("free_beam_6m", "structure.members.0.elements=2", "structure.members.1.elements=2",
                f"structure.gravity=[{g[0]},{g[1]},{g[2]}]")
    c = dataclasses.replace(base, point_loads=(), body=BodyInitial(orientation=tuple(_attitude(roll, pitch))),
                            transient=dataclasses.replace(base.transient, duration=0.3, dt=0.005))
    system, _, _ = solvers.build_system(c)
    r = solvers.simulate(c, system)
    assert r.error is None
    t = np.array(r.t)
    np.testing.assert_allclose(np.array(r.body_position), 0.5 * np.outer(t**2, g), atol=1e-9)
    np.testing.assert_allclose(np.array(r.body_velocity), np.outer(t, g), atol=1e-9)
    nodes = np.array(r.nodes)  # every node falls with the body: uniform gravity strains nothing
    fall = np.broadcast_to(0.5 * (t**2)[:, None, None] * g[None, None, :], nodes.shape)
    np.testing.assert_allclose(nodes - nodes[0], fall, atol=1e-9)
    np.testing.assert_allclose(np.array(r.eps), np.broadcast_to(r.eps[0], np.shape(r.eps)), atol=1e-10)
