"""The FEM (embedded) 25 m/s LCO of hale_wing_aero, computed once per test session: the paper
validation (tests/core/aero/test_lco.py) and the node-vs-embedded check (tests/ros/test_aero_node.py)
compare against the same 100 s run."""
import functools
import pathlib

import numpy as np

from strainbeam_ros.config import load_case
from strainbeam_ros.core import solvers

CASE = pathlib.Path(__file__).resolve().parents[1] / "config" / "cases" / "hale_wing_aero.yaml"


@functools.lru_cache(maxsize=None)
def run(modes=None, about="undeformed"):
    """(t, tip displacement, tip velocity), all in G, of the case's 100 s transient."""
    case = load_case(CASE)
    system, _, _ = solvers.build_system(case, modes=modes, about=about)
    r = solvers.simulate(case, system, record_nodes=False)
    assert r.error is None, r.error
    return np.array(r.t), np.array(r.tip_displacement), np.array(r.tip_velocity)
