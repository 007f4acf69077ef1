"""Per-step control inputs, seeded turbulence and the optional tip-loss factor."""
import dataclasses
import pathlib

import numpy as np
import pytest

from strainbeam_ros.config import load_case
from strainbeam_ros.core import solvers
from strainbeam_ros.core.integrators import generalized_alpha as ga
from strainbeam_ros.core.model import ControlSurface, Turbulence
from strainbeam_ros.core.system import Pose

CASE = pathlib.Path(__file__).resolve().parents[3] / "config" / "cases" / "hale_wing_aero.yaml"
STIFF = ["structure.members.0.root.pitch=0.0", "structure.sections.wing.stiffness.torsion=1e9",
         "structure.sections.wing.stiffness.flat_bending=1e9", "structure.sections.wing.stiffness.edge_bending=1e10"]


def _with(base, **aero):
    return dataclasses.replace(base, aero=dataclasses.replace(base.aero, **aero))


def test_deflection_input_overrides_the_case_and_is_clipped_to_the_limits():
    base = load_case(CASE, STIFF)
    c = _with(base, control_surfaces=(ControlSurface("ail", 0, 8.0, 16.0, 0.75, 0.0, -0.1, 0.1),))
    system, _, _ = solvers.build_system(c)
    q = np.zeros(system.nq)

    def lift(inputs):
        ev = system.evaluate(q, q, np.zeros(system.nu), Pose(), 0.0, with_mass=False, inputs=inputs)
        return ev.aero.node_forces[:, 2].sum()

    assert lift(None) == pytest.approx(0.0, abs=1e-9)
    l1 = lift({"deflections": {"ail": (0.05, 0.0)}})
    assert l1 > 0
    assert lift({"deflections": {"ail": (0.5, 0.0)}}) == pytest.approx(2 * l1, rel=1e-9)  # clipped at 0.1
    # and at the lower limit: lift is linear in delta, so -0.1 gives -2 l1 whatever is asked below it
    assert lift({"deflections": {"ail": (-0.05, 0.0)}}) == pytest.approx(-l1, rel=1e-9)
    assert lift({"deflections": {"ail": (-0.5, 0.0)}}) == pytest.approx(-2 * l1, rel=1e-9)  # clipped at -0.1
    assert lift({"deflections": {"ail": (-0.1, 0.0)}}) == pytest.approx(-2 * l1, rel=1e-9)
    # a deflection rate adds the flap's noncirculatory and quasi-steady rate terms
    assert lift({"deflections": {"ail": (0.05, 1.0)}}) != pytest.approx(l1, rel=1e-6)


def _tip_history(c, n=60):
    system, _, _ = solvers.build_system(c)
    s = solvers.initial(system, c)
    p = ga.AlphaParams(0.9, 30, 1e-8)
    z = []
    for _ in range(n):
        s, info = ga.step(system, s, 0.01, p)
        z.append(info.evaluation.aero.node_forces[:, 2].sum())
    return np.array(z)


def test_turbulence_is_reproducible_with_its_seed():
    base = load_case(CASE, STIFF + ["transient.initial=rest", "transient.perturbation=0.0"])
    a = _tip_history(_with(base, turbulence=Turbulence(1.0, 100.0, seed=7)))
    b = _tip_history(_with(base, turbulence=Turbulence(1.0, 100.0, seed=7)))
    c = _tip_history(_with(base, turbulence=Turbulence(1.0, 100.0, seed=8)))
    np.testing.assert_array_equal(a, b)
    assert np.abs(a - c).max() > 0.1 * np.abs(a).max() > 0


def test_tip_loss_reduces_lift_toward_the_tip():
    base = load_case(CASE, STIFF + ["structure.members.0.root.pitch=0.05"])
    out = []
    for tl in (False, True):
        c = _with(base, tip_loss=tl)
        system, _, _ = solvers.build_system(c)
        q = np.zeros(system.nq)
        ev = system.evaluate(q, q, np.zeros(system.nu), Pose(), 0.0, with_mass=False, dynamic=False)
        out.append(ev.aero.node_forces[:, 2])
    plain, lossy = out
    assert lossy.sum() < plain.sum()
    # the tip node carries a quarter of the outboard strip (centre 0.4 m from the tip, b = 0.5 m)
    F = (2 / np.pi) * np.arccos(np.exp(-0.5 * np.pi * 0.4 / 0.5))
    assert lossy[-1] == pytest.approx(F * plain[-1], rel=1e-9)
    assert lossy[5] == pytest.approx(plain[5], rel=1e-6)  # inboard strips are untouched
