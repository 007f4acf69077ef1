"""Connected members: a member hung from another at a joint (a tree of elements), against finite differences
of the tree kinematics and of the work of loads, linear beam theory of a planar L-frame (bending of both
legs + torsion of the first by the second's moment arm), and, free, momentum conservation and the six
rigid-body roots of its modes."""
import dataclasses

import numpy as np
import pytest
import scipy.linalg as sla

from strainbeam_ros.core import modal, solvers, structure as stc
from strainbeam_ros.core.model import (BodyInitial, Case, Member, PointLoad, PointMass, Section, Structure,
                                       TimeFunction, TransientSettings)
from strainbeam_ros.core.step import s2_loads as k2

EI = GJ = 1.0e3
ROD = Section(np.diag([1e6, GJ, EI, EI]), 1.0, (0.0, 0.0), (2e-4, 1e-4, 1e-4))


def _quat(axis, angle):  # (x, y, z, w)
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    return tuple(np.concatenate([np.sin(angle / 2) * a, [np.cos(angle / 2)]]))


def elbow(n=4, length=10.0, section=ROD, **kw) -> Structure:
    """Two legs at 90 degrees: leg2 hung at leg1's tip, rotated by +90 degrees about leg1's w_z."""
    return Structure((Member("leg1", length, n, section),
                      Member("leg2", length, n, section, parent=0, parent_s=length,
                             orientation=_quat((0, 0, 1), np.pi / 2))), **kw)


def tree(n=4, **kw) -> Structure:
    """A branching tree with general joints: leg2 and a branch both hung at leg1's tip (two children of one
    element), a twig hung at a station of leg2 with a rigid offset and a skew rotation, and a second
    body-rooted member."""
    return Structure((
        Member("leg1", 2.0, n, ROD, pitch=0.2),
        Member("leg2", 2.0, n, ROD, parent=0, parent_s=2.0, orientation=_quat((0, 0, 1), np.pi / 2)),
        Member("branch", 1.0, n, ROD, parent=0, parent_s=2.0, orientation=_quat((0, 1, 0), -np.pi / 3)),
        Member("twig", 1.0, n, ROD, parent=1, parent_s=1.0, root_position=(0.1, -0.2, 0.05),
               orientation=_quat((1, 2, 3), 0.9)),
        Member("other", 1.0, n, ROD, sweep=np.pi),
    ), **kw)


def _strains(asm, scale, seed=0):
    return scale * np.random.default_rng(seed).standard_normal(asm.n_eps)


def test_elbow_geometry_puts_the_second_leg_at_the_first_legs_tip_turned_90_degrees():
    asm = stc.assemble(Case("elbow", elbow()))
    k = stc.kinematics(asm, np.zeros(asm.n_eps))
    root2, tip2 = asm.node_offsets[1], asm.tip_node(1)
    np.testing.assert_allclose(k.G[root2], k.G[asm.tip_node(0)] @ stc._root_frame(asm.structure.members[1]),
                               atol=1e-14)
    np.testing.assert_allclose(k.p[root2], [10, 0, 0], atol=1e-12)
    np.testing.assert_allclose(k.p[tip2], [10, 10, 0], atol=1e-12)
    np.testing.assert_allclose(k.G[tip2][:3, 0], [0, 1, 0], atol=1e-14)  # leg2's w_x along B_y
    # bending leg1 up (kappa_y < 0 about w_y lifts w_x toward w_z) lifts leg2 rigidly with its tip
    eps = np.zeros(asm.n_eps)
    eps[asm.eps_slices[0]][2::4] = -0.01
    k = stc.kinematics(asm, eps)
    assert k.p[tip2, 2] == pytest.approx(k.p[asm.tip_node(0), 2]) and k.p[tip2, 2] > 0.4


@pytest.mark.parametrize("structure", [elbow(), tree()], ids=["elbow", "tree"])
def test_tree_jacobians_match_finite_differences(structure):
    last = 3 if len(structure.members) > 2 else 1
    asm = stc.assemble(Case("t", structure, point_loads=(PointLoad("p", last, 0.37),)))
    eps = _strains(asm, 0.05)
    k = stc.kinematics(asm, eps)
    J = k.dense_J_h()
    h = 1e-6
    fd = np.empty_like(J)
    for j in range(asm.n_eps):
        d = np.zeros(asm.n_eps)
        d[j] = h
        fd[:, j] = (stc.kinematics(asm, eps + d).h - stc.kinematics(asm, eps - d).h) / (2 * h)
    assert np.abs(fd).max() > 1.0
    np.testing.assert_allclose(J, fd, rtol=0, atol=1e-8)
    # the prefix sums the step uses (station_twists -> h rates) are the same J
    rate = _strains(asm, 1.0, seed=1)
    np.testing.assert_allclose(k.h_rates(rate), J @ rate, atol=1e-10)
    # and a rate's kinematics (V, h_dot) too
    kd = stc.kinematics(asm, eps, rate)
    np.testing.assert_allclose(kd.h_dot_rel, J @ rate, atol=1e-10)
    # a point-load station on the last hung member moves with every element up the tree
    G, Jp, Jt = k.stations[0]
    fdp = np.empty_like(Jp)
    for j in range(asm.n_eps):
        d = np.zeros(asm.n_eps)
        d[j] = h
        fdp[:, j] = (stc.kinematics(asm, eps + d).stations[0][0][:3, 3]
                     - stc.kinematics(asm, eps - d).stations[0][0][:3, 3]) / (2 * h)
    np.testing.assert_allclose(Jp, fdp, atol=1e-8)
    assert np.count_nonzero(np.abs(Jp).sum(axis=0) > 1e-12) > 4 * structure.members[0].elements


@pytest.mark.parametrize("structure", [elbow(), tree()], ids=["elbow", "tree"])
def test_generalized_forces_are_the_derivative_of_the_work(structure):
    # constant forces f_h conjugate to h on every node: Q = d/d eps (f_h . h(eps)) = J^T f_h, by the suffix
    # sums over the tree (every child's wrenches, and a hung member's root node, reach the parent element)
    asm = stc.assemble(Case("t", structure))
    eps = _strains(asm, 0.05, seed=2)
    f = np.random.default_rng(3).standard_normal(12 * asm.n_nodes)
    Q, R = stc.kinematics(asm, eps).generalized(f)
    h = 1e-6
    fd = np.empty(asm.n_eps)
    for j in range(asm.n_eps):
        d = np.zeros(asm.n_eps)
        d[j] = h
        fd[j] = f @ (stc.kinematics(asm, eps + d).h - stc.kinematics(asm, eps - d).h) / (2 * h)
    np.testing.assert_allclose(Q, fd, rtol=0, atol=1e-7 * np.abs(fd).max())
    # a load only on the child member's root node (the elbow) reaches leg1's strains
    f = np.zeros((asm.n_nodes, 4, 3))
    f[asm.node_offsets[1], 0] = (0.0, 0.0, 1.0)
    Q = stc.kinematics(asm, eps).generalized(f.reshape(-1))[0]
    assert np.abs(Q[asm.eps_slices[0]]).max() > 0.1


def test_point_load_on_the_child_member_is_its_virtual_work():
    # the compiled point-load pass (s2_loads.point_loads, walking up the tree from the station) against the
    # derivative of the work F . p(s) + M . theta of a dead force and moment at a station of the twig
    asm = stc.assemble(Case("t", tree(), point_loads=(PointLoad("p", 3, 0.37),)))
    L = asm.layout
    eps = _strains(asm, 0.05, seed=4)
    F, M = np.array([0.3, -1.2, 2.0]), np.array([0.5, 0.1, -0.7])
    k = stc.kinematics(asm, eps)
    QF = np.zeros((asm.n_eps // 4, 4))
    RB = np.zeros(6)
    k2.point_loads(L.el_parent, L.st_el, k.G_st, k.XiF, k.XiO, np.eye(3), np.array([asm.n_nodes]),
                   F[None], M[None], np.zeros(1, np.bool_), np.ones(1), QF, RB)
    _, Jp, Jt = k.stations[0]
    h = 1e-6
    fd = np.empty(asm.n_eps)
    for j in range(asm.n_eps):
        d = np.zeros(asm.n_eps)
        d[j] = h
        fd[j] = F @ (stc.kinematics(asm, eps + d).stations[0][0][:3, 3]
                     - stc.kinematics(asm, eps - d).stations[0][0][:3, 3]) / (2 * h)
    np.testing.assert_allclose(QF.reshape(-1), fd + Jt.T @ M, atol=1e-8)
    np.testing.assert_allclose(Jp.T @ F, fd, atol=1e-8)


def _l_frame(n, P=0.01, tip_mass=None):
    masses = (PointMass("m", 1, 10.0, tip_mass),) if tip_mass else ()
    st = dataclasses.replace(elbow(n), point_masses=masses)
    return Case("L", st, point_loads=(PointLoad("P", 1, 10.0, (0.0, 0.0, P)),), tip_member=1)


L_COMPLIANCE = 10.0**3 / (3 * EI) * 2 + 10.0**3 / GJ  # m/N: bending of leg2 and leg1, torsion of leg1


def test_l_frame_tip_deflection_matches_bending_and_torsion_of_both_legs():
    P = 0.01
    out = []
    for n in (4, 8, 16):
        sys, _, _ = solvers.build_system(_l_frame(n, P))
        r = solvers.static(sys)
        out.append(r.kin.p[sys.asm.tip_node(1), 2])
    # constant-strain elements converge at second order to delta = P L^3/(3EI) x 2 + P L^3/GJ
    err = [abs(d / (P * L_COMPLIANCE) - 1.0) for d in out]
    assert err[-1] < 2e-3
    assert err[0] / err[1] == pytest.approx(4.0, rel=0.15) and err[1] / err[2] == pytest.approx(4.0, rel=0.15)


def test_l_frame_frequencies_converge_and_agree_with_its_stiffness():
    # a heavy tip mass on the L-frame: the fundamental is sqrt(k / (M + m_eff)) with k the closed-form tip
    # stiffness 1/L_COMPLIANCE and m_eff <= the 20 kg of the legs (0.1 % of M in frequency)
    M = 1.0e4
    f1 = []
    for n in (8, 16):
        m = solvers.modes_of(_l_frame(n, tip_mass=M))
        f1.append(m.frequencies_hz[0])
    f_k = np.sqrt(1.0 / L_COMPLIANCE / M) / (2 * np.pi)
    assert f1[-1] == pytest.approx(f_k, rel=2e-3)
    assert abs(f1[0] / f1[1] - 1.0) < 1e-3
    # the bare frame's first five frequencies converge at second order (changes 8 -> 16 -> 32 elements per
    # leg fall by 4) and are within 0.3 % at 16
    fa, fb, fc = (solvers.modes_of(_l_frame(n)).frequencies_hz[:5] for n in (8, 16, 32))
    np.testing.assert_allclose((fa - fb) / (fb - fc), 4.0, rtol=0.15)
    np.testing.assert_allclose(fb, fc, rtol=3e-3)


def _free_tree_case(dt, duration=0.6):
    st = dataclasses.replace(tree(4), boundary="free")
    pulse = TimeFunction("hat", duration=0.1, start=0.05)
    loads = (
        # internal: a force pair at the elbow, one half on each side of the joint, and a moment pair
        PointLoad("f+", 0, 2.0, (0.0, 4.0, 30.0), time=pulse),
        PointLoad("f-", 1, 0.0, (0.0, -4.0, -30.0), time=pulse),
        PointLoad("m+", 3, 1.0, moment=(5.0, -3.0, 8.0), time=pulse),
        PointLoad("m-", 2, 0.5, moment=(-5.0, 3.0, -8.0), time=pulse),
    )
    return Case("free-tree", st, point_loads=loads,
                transient=TransientSettings(duration=duration, dt=dt, rho_inf=1.0),
                body=BodyInitial(velocity=(0.4, -0.2, 0.1), angular_velocity=(0.3, -0.5, 0.8),
                                 position=(1.0, 2.0, -0.5)))


def test_free_tree_keeps_linear_and_angular_momentum_through_an_internal_pulse():
    drift = []
    for dt in (0.01, 0.005):
        c = _free_tree_case(dt)
        system, _, _ = solvers.build_system(c)
        r = solvers.simulate(c, system, record_nodes=False)
        assert r.error is None
        P, H = np.array(r.momentum), np.array(r.angular_momentum)
        assert np.max(r.strain_energy) > 10 * r.strain_energy[0] + 1e-3  # the pulse deforms the tree
        drift.append((np.abs(P - P[0]).max() / np.linalg.norm(P[0]), np.abs(H - H[0]).max() / np.linalg.norm(H[0])))
    # second-order integrator (docs/numerics.md 8-9): the drift is the time discretization's (measured at
    # 5 ms: 1.9e-5 of |P|, 1.3e-5 of |H|), cut by 3.2 and 3.7 at dt/2
    assert drift[1][0] < 1e-4 and drift[1][1] < 1e-4, drift
    assert drift[0][0] / drift[1][0] > 3.0 and drift[0][1] / drift[1][1] > 3.0, drift


def test_free_tree_modes_have_six_rigid_body_roots_at_zero():
    asm = stc.assemble(Case("free-tree", dataclasses.replace(tree(4), boundary="free")))
    M = modal.mass_matrix(asm, asm.eps0)
    K = np.zeros_like(M)
    K[:asm.n_eps, :asm.n_eps] = asm.K
    lam = np.sort(sla.eigh(K, M, eigvals_only=True))
    assert np.all(np.abs(lam[:6]) < 1e-9 * lam[6]), lam[:8]
    assert lam[6] > 1.0  # then the elastic ones
    m = modal.normal_modes(asm)
    np.testing.assert_allclose(m.frequencies_hz[:3], np.sqrt(lam[6:9]) / (2 * np.pi), rtol=1e-10)
