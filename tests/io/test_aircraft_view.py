"""The whole aircraft and the body's path, in beam/markers and in the rerun view (hale_aircraft from trim,
8 elements per wing half, 0.3 s recorded offline as the solver node publishes it).

* beam/markers: a reference line for every member (wing halves, boom, tails), a surface for every lifting
  member, and the body's path: a line strip through B's origin at every state so far, REP-103 axes.
* The rerun view: the beam's segments over every member, the outline of every lifting member at every
  sample (the members' node counts differ), and world/path, at each sample the body's positions up to it.
* The path stays bounded on a long run (io/trail.py): evenly spaced in time, the newest position last.
"""
import numpy as np
import pytest

from strainbeam_ros.config import load_case, resolve_case_path
from strainbeam_ros.core import solvers, trim as tr
from strainbeam_ros.io import beam_run as br
from strainbeam_ros.io import rerun_view as rv
from strainbeam_ros.io.trail import Trail
from strainbeam_ros.ros import frames, messages, offline, outputs

from test_view import column, rrd_entities

SETS = ["structure.members.0.elements=8", "structure.members.1.elements=8", "transient.initial=trim",
        "transient.duration=0.3"]


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    """(case, system, states, bag folder) of 0.3 s of the trimmed aircraft."""
    case = tr.flying_case(load_case(resolve_case_path("hale_aircraft"), SETS))
    bag = tmp_path_factory.mktemp("aircraft") / "bag"
    system, aero, server = offline.build(case, "embedded")
    states = []
    with offline.BagSink(case, system, aero, server, bag, case_ref="hale_aircraft", overrides=SETS) as sink:
        def on_step(s, info):
            states.append(s)
            sink.on_step(s, info)

        r = solvers.simulate(case, system, record_nodes=False, on_step=on_step)
    assert r.error is None
    return case, system, states, bag


def test_markers_draw_every_member_and_the_body_path(flight):
    case, system, states, _ = flight
    out = outputs.Outputs(case, system, embedded_aero=system.aero)
    seen = []
    for s in states:
        ev = system.evaluate(s.q, s.qd, s.u, s.pose, s.t, with_mass=False)
        msgs = dict((t, m) for t, m in out.messages(s, ev, 1, 0.0))
        seen.append(frames.vector_to_ros(s.pose.P_B))
        if "beam/markers" not in msgs:
            continue
        by = {(m.ns, m.id): m for m in msgs["beam/markers"].markers}
        names = [m.name for m in case.structure.members]
        assert {i for ns, i in by if ns == "reference_line"} == set(range(len(names)))  # every member
        assert {i for ns, i in by if ns == "surface"} == set(case.aero.members)
        if len(seen) >= 2:
            path = by[("body_path", 0)]
            assert path.type == messages.MARKER_LINE_STRIP
            pts = np.array([[p.x, p.y, p.z] for p in path.points])
            np.testing.assert_allclose(pts, np.array(seen), atol=1e-12)
    # 0.3 s at 25 m/s: the body flew about 7.5 m forward (REP-103 x) and the path holds it
    assert len(seen) == 31
    assert 7.0 < seen[-1][0] - seen[0][0] < 8.0
    # the serialized markers (what the node publishes) carry the same path
    s = states[-1]
    ev = system.evaluate(s.q, s.qd, s.u, s.pose, s.t, with_mass=False)
    typed = dict(out.messages(s, ev, 1, 0.0))["beam/markers"]
    cdr = dict(out.serialized(s, ev, 1, 0.0))["beam/markers"]
    from rclpy.serialization import deserialize_message
    from visualization_msgs.msg import MarkerArray

    def path_of(ma):
        m = next(m for m in ma.markers if m.ns == "body_path")
        return np.array([[p.x, p.y, p.z] for p in m.points])

    np.testing.assert_array_equal(path_of(deserialize_message(cdr, MarkerArray)), path_of(typed))


def test_rerun_view_draws_every_member_and_the_body_path(flight, tmp_path):
    case, _, states, bag = flight
    run = br.load_run(bag, case="hale_aircraft", overrides=SETS)
    out = tmp_path / "aircraft.rrd"
    rv.save_rrd(run, out)
    ents = rrd_entities(out)
    T = len(run.t)
    assert T == len(states)
    strips = column(ents["/world/beam"], "strips")
    assert all(len(s) == run.n_nodes - len(run.member_names) for s in strips)  # segments of every member
    wing = column(ents["/world/wing"], "strips")
    assert len(wing) == T and all(len(w) == len(case.aero.members) for w in wing)
    # each outline: leading edge root to tip, trailing edge back, closed: 2 n + 1 points of the member's n nodes
    counts = [run.member_node_counts[m] for m in case.aero.members]
    assert [len(o) for o in wing[-1]] == [2 * n + 1 for n in counts]
    path = column(ents["/world/path"], "strips")
    assert len(path) == len(run.body.t)
    body = frames.vector_to_ros(np.array([s.pose.P_B for s in states]))
    for k in (1, len(path) - 1):
        np.testing.assert_allclose(np.array(path[k][0]), body[:k + 1], atol=1e-5)  # float32 in the file


def test_the_trail_stays_bounded_evenly_spaced_and_ends_at_the_newest():
    tr_ = Trail(cap=8)
    for k in range(100):
        tr_.add(0.1 * k, [k, 0.0, 0.0])
        tr_.add(0.1 * k, [-1.0, 0.0, 0.0])  # the same state again: ignored
        pts = tr_.points()[:, 0]
        assert len(pts) <= 9 and pts[0] == 0 and pts[-1] == k
        d = np.diff(pts[:-1])
        assert np.all(d == d[0]) if len(d) else True
    tr_.add(0.0, [5.0, 0.0, 0.0])  # a rewind starts over
    np.testing.assert_array_equal(tr_.points(), [[5.0, 0.0, 0.0]])


def test_the_view_draws_the_surfaces_a_control_drives(flight):
    case, _, _, _ = flight
    sc = rv.Scene.for_beam(["a"], [3], [0.0, 0.5, 1.0], case)
    nan = np.nan
    d = sc.surface_deflections({"aileron": np.array([nan, 0.1, 0.9]), "rudder": np.array([0.05, 0.05, nan])})
    # before its first command a surface keeps the case's deflection; the aileron control drives both
    # halves (the left one's own deflection of the same sign: it flies rolled by pi); the limits clip
    np.testing.assert_allclose(d["aileron_right"], [0.0, 0.1, 0.5])
    np.testing.assert_allclose(d["aileron_left"], [0.0, 0.1, 0.5])
    np.testing.assert_allclose(d["rudder"], [0.05, 0.05, 0.0])
    trimmed = {cs.name: cs.deflection for cs in case.aero.control_surfaces}
    np.testing.assert_allclose(d["elevator_right"], trimmed["elevator_right"])
    assert sc.surface_deflections({}) == {}
