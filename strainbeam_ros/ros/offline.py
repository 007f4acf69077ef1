"""A run recorded to a bag without a ROS graph: what a lock-step launch would publish, serialized.

The system is built and stepped exactly as the solver node does (aero in `node` mode: the
same partitioned coupling, with the aero side's InflowServer in-process instead of in the
aero node; `embedded`: the monolithic model), and ros/outputs.py builds the messages, so
the bag holds the same topics, types and bytes as a recorded `strainbeam launch` of the
case in lock-step, as a DDS recording has them:

- every message padded with zeros to a multiple of 4 bytes, as a DDS writer puts it on the wire
  (so a StrainGauge is 64 bytes, not the 61 its CDR layout ends at);
- each topic with the QoS its node offers (aero/state from the aero node: reliable,
  transient-local; everything else reliable, volatile), as discovery reports it;
- /diagnostics where the solver node publishes it: at every 10th step and once at the end
  ("finished"), with the same status name and keys; the wall-clock figures (real-time factor)
  are the offline run's own, and the node-only ones (aero link waits, pacing) are left out.

Not in it: the coupling protocol's own traffic (aero/motion, aero/loads), /rosout and
/parameter_events (neither is in a recorded launch).  Log time = sim time in ns, as the recorder
does.  The resolved case travels in the bag's custom_data (io/case_data.py).
"""
from __future__ import annotations

import time

from ..core import solvers
from ..core.aero import partitioned
from ..core.integrators import generalized_alpha as ga
from ..io.bag import BagWriter
from ..io.bag.writer import qos_profile, qos_yaml
from . import messages, outputs

# what the nodes' publishers offer, as DDS discovery reports it (history/depth are not announced):
# the aero node's aero/state (aero_node.STATE_QOS) and the solver's topics are reliable, volatile (the
# writer's default), tf_static transient local.  tests/io/test_offline_vs_recorded.py checks them
# against the nodes' own profiles and a recorded launch.
OFFERED_QOS = {"aero/state": qos_yaml([qos_profile(durability="volatile")])}
LATCHED_QOS = qos_yaml([qos_profile(durability="transient_local")])  # the solver's outputs.LATCHED topics
DIAGNOSTICS_TOPIC = "/diagnostics"
DIAGNOSTICS_EVERY = 10  # steps, as the solver node's publish()
SOLVER_NODE_NAME = "strainbeam_solver"


def dds_padded(data: bytes) -> bytes:
    """The payload as a DDS writer sends it: zero padding to a multiple of 4 bytes."""
    pad = -len(data) % 4
    return data + bytes(pad) if pad else data


def diagnostics_cdr(ns: int, name: str, values: dict, level: int = 0, message: str = "running") -> bytes:
    """diagnostic_msgs/DiagnosticArray of one status (what messages.diagnostics builds), serialized."""
    w = messages.Cdr()
    w.header(ns, "")
    w.u32(1)  # status[]
    w.u8(level)
    w.string(name)
    w.string(message)
    w.string("strainbeam")
    w.u32(len(values))
    for k, v in values.items():
        w.string(str(k))
        w.string(str(v))
    return dds_padded(w.bytes())


class _Bag(BagWriter):
    """The bag of a BagSink: whoever closes it (the sink, or the CLI directly) gets the final status."""

    before_close = None

    def close(self) -> None:
        try:
            if not self._closed and not self._sink.failed and self.before_close is not None:
                cb, self.before_close = self.before_close, None
                cb()
        finally:  # a write error in the last status still closes the file (left for repair)
            super().close()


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
                 overrides=(), **writer_options):
        self.case, self.system, self.aero, self.server = case, system, aero, server
        self.out = outputs.Outputs(case, system, frame_prefix, aero if server is None and aero is not None else None)
        # the case travels with the bag (rosbag2 custom_data: the resolved YAML text), so view/plot
        # rebuild modes and geometry from the bag alone, wherever it is copied
        custom = None
        if case_ref:
            from ..io.case_data import case_custom_data

            custom = case_custom_data(case_ref, overrides)
        self.bag = _Bag(bag_dir, custom_data=custom, **writer_options)
        self.bag.before_close = self._finished
        # aero/state comes from the aero node in node mode (its QoS), from the solver node when embedded
        offered = dict(OFFERED_QOS) if server is not None else {}
        offered.update({topic: LATCHED_QOS for topic in outputs.LATCHED})
        for topic, ty in outputs.topic_types(case, aero is not None).items():
            self.bag.add_topic(topic, ty, offered.get(topic))
        self.bag.add_topic(DIAGNOSTICS_TOPIC, "diagnostic_msgs/msg/DiagnosticArray")
        self.aero_mode = "none" if case.aero is None else ("node" if server is not None else "embedded")
        self.messages = 0
        self.wall_start = time.monotonic()
        self._last = None  # (ns, step, iterations, residual) of the latest state

    def close(self) -> None:
        self.bag.close()

    def _diagnose(self, message: str = "running") -> None:
        ns, step, iterations, residual = self._last
        wall = max(time.monotonic() - self.wall_start, 1e-9)
        t = ns * 1e-9
        values = {"step": step, "sim_time_s": f"{t:.6f}", "real_time_factor": f"{t / wall:.4f}",
                  "solver_iterations": iterations, "relative_residual": f"{residual:.3e}", "rejected_commands": 0,
                  "command_timeouts": 0, "pace": "offline", "aero_mode": self.aero_mode}
        c = partitioned.coupling_of(self.system)
        if c is not None:
            values.update({"aero_coupling": "predicted" if c.predict else "linearized",
                           "aero_linearizations": c.linearizations, "aero_predicted_steps": c.predicted,
                           "aero_linearization_error": f"{c.linearization_error:.3e}",
                           "aero_linearization_error_max": f"{c.linearization_error_max:.3e}"})
        self.bag.write(DIAGNOSTICS_TOPIC, ns, diagnostics_cdr(ns, SOLVER_NODE_NAME, values, 0, message))
        self.messages += 1

    def _finished(self) -> None:
        if self._last is not None:
            self._diagnose("finished")

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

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
            self.bag.write(topic, ns, dds_padded(data))
        self.messages += len(msgs)
        self._last = (ns, s.index, info.iterations if info else 0, info.residual if info else 0.0)
        if s.index % DIAGNOSTICS_EVERY == 0:
            self._diagnose()


def record(case, bag_dir, duration: float | None = None, aero_mode: str = "node", modes: int | None = None,
           about: str | None = None, frame_prefix: str = "", progress=None):
    """Simulate the case into a bag folder; returns the core's TransientResult."""
    system, aero, server = build(case, aero_mode, modes, about)
    with BagSink(case, system, aero, server, bag_dir, frame_prefix, case_ref=case.name) as sink:
        return solvers.simulate(case, system, duration, progress=progress, record_nodes=False,
                                on_step=sink.on_step)
