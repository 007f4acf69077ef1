"""The step kernels' compiled code, as numba caches it: one specialization per argument type, none on a
literal.  A constant passed from one compiled function to another (`evaluate(..., True, ...)`) types as
Literal[bool](True), and numba then compiles the callee's whole tree a second time beside the bool one
that Python calls: 16 % of the suite's one kernel compile went there."""
import pickle

from strainbeam_ros.core import step
from strainbeam_ros.core.step.warmup import warmup


def _cached_signatures():
    """{index file name: [signature strings]} of every cached kernel (numba's .nbi index: a pickled
    version stamp, then the pickled (source stamp, {(signature, target, ...): object file}))."""
    out = {}
    for d in step._cache_dirs():
        for f in d.rglob("*.nbi") if d.is_dir() else ():
            with open(f, "rb") as fh:
                pickle.load(fh)
                _, overloads = pickle.loads(fh.read())
            out[f.name] = [str(k[0]) for k in overloads]
    return out


def test_no_kernel_is_compiled_for_a_literal_argument():
    warmup()  # compiles on a cold cache, loads otherwise; either way the index files then exist
    sigs = _cached_signatures()
    assert any(name.startswith("s4_residual.evaluate-") for name in sigs), sorted(sigs)
    literal = {name: s for name, ss in sigs.items() for s in ss if "Literal[" in s}
    assert not literal, literal
    # the residual's tree is the bulk of the compile: it is built once
    assert [len(ss) for name, ss in sigs.items() if name.startswith("s4_residual.evaluate-")] == [1]
