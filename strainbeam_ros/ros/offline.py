"""A run recorded to a bag without a ROS graph: what a lock-step launch would publish, serialized.

The system is built and stepped exactly as the solver node does (aero in `node` mode: the
same partitioned coupling, with the aero side's InflowServer in-process instead of in the
aero node; `embedded`: the monolithic model), and ros/outputs.py builds the messages, so
the bag holds the same topics, types and bytes as a recorded `strainbeam launch` of the
case in lock-step.  Not in it: the coupling protocol's own traffic (aero/motion,
aero/loads), /diagnostics (wall-clock figures) and /rosout, /parameter_events.
Log time = sim time in ns, as the recorder does.
"""
from __future__ import annotations

import json

from ..core import solvers
from ..core.aero import partitioned
from ..core.integrators import generalized_alpha as ga
from ..io.bag import BagWriter
from . import outputs


def build(case, aero_mode: str = "node", modes: int | None = None, about: str | None = None):
    """(system, aero model or None, in-process inflow server or None), built as the solver node builds them."""
    system, _, _ = solvers.build_system(case, modes=modes, about=about)
    server = None
    aero = system.aero
    if case.aero is not None and aero_mode == "node":
        system, server = partitioned.in_process(system, ga.AlphaParams.of(case.transient))
    return system, aero, server


class BagSink:
    """Writes every state `solvers.simulate` reports (its `on_step`) as the nodes would publish it."""

    def __init__(self, case, system, aero, server, bag_dir, frame_prefix: str = "", case_ref: str | None = None,
                 overrides=()):
        self.case, self.system, self.aero, self.server = case, system, aero, server
        self.out = outputs.Outputs(case, system, frame_prefix, aero if server is None and aero is not None else None)
        # the case travels with the bag (rosbag2 custom_data), so view/plot can rebuild modes and geometry
        custom = {"case": case_ref, "overrides": json.dumps(list(overrides))} if case_ref else None
        self.bag = BagWriter(bag_dir, custom_data=custom)
        for topic, ty in outputs.topic_types(case, aero is not None).items():
            self.bag.add_topic(topic, ty)
        self.messages = 0

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.bag.close()

    def on_step(self, s, info):
        ev = info.evaluation if info is not None else self.system.evaluate(s.q, s.qd, s.u, s.pose, s.t,
                                                                             with_mass=False)
        self.out.update_gauges(s.t, ev)
        msgs = self.out.serialized(s, ev, info.iterations if info else 0, info.residual if info else 0.0)
        if self.server is not None:
            st = self.server.committed
            msgs[-1:-1] = [("aero/state", m) for m in outputs.aero_states_cdr(
                self.case, self.aero, st.t, st.lam, self.server.last_evaluation)]
        ns = int(round(s.t * 1e9))
        for topic, data in msgs:
            self.bag.write(topic, ns, data)
        self.messages += len(msgs)


def record(case, bag_dir, duration: float | None = None, aero_mode: str = "node", modes: int | None = None,
           about: str | None = None, frame_prefix: str = "", progress=None):
    """Simulate the case into a bag folder; returns the core's TransientResult."""
    system, aero, server = build(case, aero_mode, modes, about)
    with BagSink(case, system, aero, server, bag_dir, frame_prefix, case_ref=case.name) as sink:
        return solvers.simulate(case, system, duration, progress=progress, record_nodes=False,
                                on_step=sink.on_step)
