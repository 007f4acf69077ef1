"""domain(): two test processes on one machine never get the same ROS domain at once."""
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def _python(code: str) -> list:
    return [sys.executable, "-c", f"import sys; sys.path.insert(0, {str(HERE)!r}); import graph_helpers as g; {code}"]


def test_a_domain_held_by_one_test_process_is_not_handed_to_another():
    import graph_helpers as g

    # one test process takes HELD + 2 domains and lives on: it holds its newest HELD, not the two before
    first = subprocess.Popen(_python(f"print(*[g.domain() for _ in range({g.HELD + 2})], flush=True); "
                                     "sys.stdin.read()"), stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        taken = [int(x) for x in first.stdout.readline().split()]
        assert len(set(taken)) == g.HELD + 2
        released, held = taken[:2], taken[2:]

        def run(code):
            r = subprocess.run(_python(code), capture_output=True, text=True, timeout=120)
            assert r.returncode == 0, r.stderr
            return r.stdout.split()

        # another process can take the two released ones and none of the held ones
        assert run(f"print(*[g._reserve(d) for d in {taken}])") == ["True"] * 2 + ["False"] * g.HELD
        # one that has had every other domain already gets the two released ones, then (all the rest
        # being held) any
        rest = sorted(set(range(g.FIRST, g.FIRST + g.COUNT)) - set(taken))
        got = [int(x) for x in run(f"g._used.update({rest}); print(*[g.domain() for _ in range(3)])")]
        assert sorted(got[:2]) == sorted(released) and got[2] in held, (got, taken)
    finally:
        first.stdin.close()
        first.wait(timeout=60)


def test_a_pinned_domain_stays_held_while_the_process_takes_others():
    import graph_helpers as g

    # a parallel-run worker pins its in-process domain, then its tests take more than HELD others
    first = subprocess.Popen(_python(f"p = g.pinned_domain(); o = [g.domain() for _ in range({g.HELD + 2})]; "
                                     "print(p, *o, flush=True); sys.stdin.read()"),
                             stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        pinned, *others = [int(x) for x in first.stdout.readline().split()]
        assert pinned not in others and g.FIRST <= pinned < g.FIRST + g.COUNT
        r = subprocess.run(_python(f"print(g._reserve({pinned}), g._reserve({others[0]}))"),
                           capture_output=True, text=True, timeout=120)
        assert r.returncode == 0, r.stderr
        # the pinned one is still held; the oldest of the others has been let go
        assert r.stdout.split() == ["False", "True"]
    finally:
        first.stdin.close()
        first.wait(timeout=60)
