"""Resource guards and error lines of the CLI (issue "Hold up under faults"): each fault injected, the exact
exit code and the one stderr line asserted.  In-process through `cli.main` (the guards act before anything
large is allocated, so each call costs milliseconds), except where a real process is the point."""
from __future__ import annotations

import contextlib
import io
import os
import subprocess
import sys
from pathlib import Path

import pytest

from strainbeam_ros import cli
from strainbeam_ros.config import DENSE_MATRICES, LIMIT_DEFAULTS, machine_memory

sys.path.insert(0, str(Path(__file__).resolve().parent))
import option_fuzz  # noqa: E402

SECRET = "s3cr3t-HASH-f00d"


def main(*argv: str, env: dict | None = None, monkeypatch=None) -> tuple[int, str, str]:
    if env:
        for k, v in env.items():
            monkeypatch.setenv(k, v)
    err, out = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        code = cli.main(list(argv))
    return code, err.getvalue(), out.getvalue()


def one_line(code: int, stderr: str, expected: int) -> str:
    assert code == expected, (code, stderr)
    assert "Traceback" not in stderr and "internal error" not in stderr, stderr
    lines = stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("strainbeam: error: "), stderr
    return lines[0]


@pytest.fixture(scope="module")
def small_bag(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("bag")
    with contextlib.redirect_stdout(io.StringIO()):
        assert cli.main(["simulate", "cantilever_1m", "--duration", "0.005", "--out", str(d / "run")]) == 0
    return d / "run" / "bag"


# ---------------------------------------------------------------- case files

def test_fifo_is_refused_without_blocking(tmp_path):
    fifo = tmp_path / "case.yaml"
    os.mkfifo(fifo)  # opening it for reading would wait for a writer forever
    line = one_line(*main("modes", str(fifo))[:2], 2)
    assert line == f"strainbeam: error: {fifo}: is a FIFO, not a case file (case files are regular files)"


def test_directory_is_refused(tmp_path):
    line = one_line(*main("static", str(tmp_path))[:2], 2)
    assert line == f"strainbeam: error: {tmp_path}: is a directory, not a case file (case files are regular files)"


def test_dev_zero_is_refused_before_reading():
    # before: read until the out-of-memory killer
    line = one_line(*main("modes", "/dev/zero")[:2], 2)
    assert line == ("strainbeam: error: /dev/zero: is a character device, not a case file "
                    "(case files are regular files)")


def test_two_mib_file_is_refused_and_the_limit_can_be_raised(tmp_path, monkeypatch):
    big = tmp_path / "big.yaml"
    big.write_text("name: big\n" + "# padding\n" * (2 * 1024 * 1024 // 10))
    assert big.stat().st_size > 2 << 20
    line = one_line(*main("modes", str(big))[:2], 2)
    assert line == (f"strainbeam: error: {big}: is larger than the case-file limit of {1 << 20} bytes; not a case "
                    f"file (a larger one needs STRAINBEAM_MAX_CASE_BYTES=BYTES)")
    # the variable moves the limit: the shipped cantilever (a few kB) is refused below its size
    case = Path(__file__).resolve().parents[2] / "config" / "cases" / "cantilever_1m.yaml"
    code, err, _ = main("modes", str(case), env={"STRAINBEAM_MAX_CASE_BYTES": "100"}, monkeypatch=monkeypatch)
    assert "is larger than the case-file limit of 100 bytes" in one_line(code, err, 2)
    code, err, _ = main("modes", str(case), env={"STRAINBEAM_MAX_CASE_BYTES": str(case.stat().st_size)},
                        monkeypatch=monkeypatch)
    assert code == 0, err


@pytest.mark.parametrize("text, words", [
    # /etc/shadow: one YAML mapping of lines; before, the error line echoed the first one
    (f"root:{SECRET}:20228:0:99999:7:::\ndaemon:*:20228:0:99999:7:::\n",
     "not a case file: none of its 2 top-level key(s) is a case key"),
    (f"{SECRET} and more text\n", "expected a mapping at the top level, got a string"),
    (f"- {SECRET}\n- b\n", "expected a mapping at the top level, got a list"),
    (f"name: x\n{SECRET}: 1\n", "unknown key"),  # a case with a typo still names its key (shortened)
])
def test_non_case_content_is_never_echoed(tmp_path, text, words):
    f = tmp_path / "file"
    f.write_text(text)
    line = one_line(*main("modes", str(f))[:2], 2)
    assert words in line
    if "unknown key" not in words:
        assert SECRET not in line


def test_long_unknown_key_is_shortened(tmp_path):
    f = tmp_path / "case.yaml"
    f.write_text("name: x\n" + "k" * 500 + ": 1\n")
    line = one_line(*main("modes", str(f))[:2], 2)
    assert line == f"strainbeam: error: {f}: {'k' * 37}...: unknown key"


def test_binary_file_is_refused_without_its_bytes(tmp_path):
    f = tmp_path / "blob.yaml"
    f.write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(range(256)) + SECRET.encode())
    line = one_line(*main("modes", str(f))[:2], 2)
    assert line == f"strainbeam: error: {f}: is not a text (UTF-8) file, not a case file"


def test_unreadable_file(tmp_path, monkeypatch):
    f = tmp_path / "case.yaml"
    f.write_text(f"name: {SECRET}\n")
    f.chmod(0)
    if os.geteuid() == 0:  # root reads mode-0 files: let the open fail as it does for anyone else
        real_open = os.open

        def deny(path, *a, **k):
            if str(path) == str(f):
                raise PermissionError(13, "Permission denied", str(path))
            return real_open(path, *a, **k)

        monkeypatch.setattr(os, "open", deny)
    line = one_line(*main("modes", str(f))[:2], 2)
    assert line == f"strainbeam: error: {f}: cannot read case file: Permission denied"


# ---------------------------------------------------------------- size limits

def test_element_limit_names_the_limit_and_its_variable(monkeypatch):
    # before: `structure.elements=10000` allocated 13 GB and went on growing
    line = one_line(*main("modes", "cantilever_1m", "--set", "structure.elements=10000")[:2], 2)
    assert line.endswith("cantilever_1m.yaml: structure.elements: 10000 elements in total exceed the limit of 2000 "
                         "(STRAINBEAM_MAX_ELEMENTS=N raises it)")
    # raised, the memory estimate refuses it instead, saying how much it would take
    code, err, _ = main("modes", "cantilever_1m", "--set", "structure.elements=10000",
                        env={"STRAINBEAM_MAX_ELEMENTS": "100000"}, monkeypatch=monkeypatch)
    line = one_line(code, err, 2)
    n = 4 * 10000
    assert f"the model's {n} DOF ({DENSE_MATRICES} dense {n}x{n} matrices) needs an estimated " \
           f"{DENSE_MATRICES * 8 * n * n / 1e9:.3g} GB of memory" in line
    assert f"more than 0.5 of this machine's {machine_memory() / 1e9:.3g} GB (STRAINBEAM_MEMORY_FRACTION" in line


def test_memory_estimate_uses_the_documented_fraction(monkeypatch):
    # 80 strain DOF: 24 * 8 * 80^2 bytes = 1.23 MB, over a millionth of any machine here
    code, err, _ = main("static", "cantilever_1m", env={"STRAINBEAM_MEMORY_FRACTION": "1e-6"},
                        monkeypatch=monkeypatch)
    line = one_line(code, err, 2)
    assert "the model's 80 DOF (24 dense 80x80 matrices) needs an estimated 0.00123 GB of memory, more than " \
           "1e-06 of this machine's" in line
    monkeypatch.delenv("STRAINBEAM_MEMORY_FRACTION")
    code, _, out = main("static", "cantilever_1m", "--json")
    assert code == 0 and '"tip"' in out


@pytest.mark.parametrize("name, value", [("STRAINBEAM_MAX_ELEMENTS", "abc"), ("STRAINBEAM_MAX_STEPS", "-3"),
                                         ("STRAINBEAM_MEMORY_FRACTION", "2")])
def test_bad_limit_variable_is_one_line(monkeypatch, name, value):
    code, err, _ = main("simulate", "cantilever_1m", "--duration", "0.002", env={name: value},
                        monkeypatch=monkeypatch)
    line = one_line(code, err, 2)
    assert line.startswith(f"strainbeam: error: {name}: expected ") and repr(value) in line


def test_step_limit_on_options_and_on_the_case(monkeypatch):
    # before: 10^18 steps accepted
    line = one_line(*main("simulate", "cantilever_1m", "--duration", "1e9", "--dt", "1e-9")[:2], 2)
    assert line == ("strainbeam: error: --duration 1e+09 s / --dt 1e-09 s = 1e+18 time steps exceed the limit of "
                    "1000000 (STRAINBEAM_MAX_STEPS=N raises it)")
    line = one_line(*main("simulate", "cantilever_1m", "--duration", "1e308", "--dt", "1e-308")[:2], 2)
    assert "inf time steps exceed the limit" in line
    # the case's own transient block (a --set here) is named as such
    line = one_line(*main("simulate", "cantilever_1m", "--set", "transient.dt=1e-9")[:2], 2)
    assert line.endswith("cantilever_1m.yaml: transient.duration 1 s / transient.dt 1e-09 s = 1e+09 time steps "
                         "exceed the limit of 1000000 (STRAINBEAM_MAX_STEPS=N raises it)")
    # the variable moves the limit both ways: 3 steps refused at 2, run at 3
    args = ("simulate", "cantilever_1m", "--duration", "0.003", "--dt", "0.001", "--json")
    code, err, _ = main(*args, env={"STRAINBEAM_MAX_STEPS": "2"}, monkeypatch=monkeypatch)
    assert "3 time steps exceed the limit of 2" in one_line(code, err, 2)
    code, err, out = main(*args, env={"STRAINBEAM_MAX_STEPS": "3"}, monkeypatch=monkeypatch)
    assert code == 0 and '"steps": 3' in out, err


def test_sweep_size_limit(monkeypatch):
    # before: `flutter --speeds 1:2:100000` ran for minutes
    line = one_line(*main("flutter", "hale_wing_aero", "--speeds", "1:2:100000")[:2], 2)
    assert line == ("strainbeam: error: argument --speeds: N = 100000 speeds exceed the limit of "
                    f"{LIMIT_DEFAULTS['speeds']} (STRAINBEAM_MAX_SPEEDS=N raises it)")
    code, err, _ = main("flutter", "hale_wing_aero", "--speeds", "20:30:3", env={"STRAINBEAM_MAX_SPEEDS": "2"},
                        monkeypatch=monkeypatch)
    assert "N = 3 speeds exceed the limit of 2" in one_line(code, err, 2)


# ---------------------------------------------------------------- the internal errors

def test_infinite_speed_is_a_usage_error():
    # before: internal error: ValueError: array must not contain infs or NaNs (exit 1)
    line = one_line(*main("flutter", "hale_wing_aero", "--speeds", "1:inf:3")[:2], 2)
    assert line == ("strainbeam: error: argument --speeds: expected finite 0 < START < STOP and N >= 2, "
                    "got '1:inf:3'")


def test_view_save_into_proc_is_an_output_error(small_bag):
    # before: internal error: RuntimeError: Failed to create file (exit 1)
    line = one_line(*main("view", str(small_bag), "--save", "/proc/x.rrd")[:2], 2)
    assert line.startswith("strainbeam: error: view: --save /proc/x.rrd: cannot write there: ")


def test_more_modes_than_the_case_has_is_a_usage_error():
    # before: exit 3 (solver error); the cantilever's 20 elements have 20 flat-bending modes
    line = one_line(*main("simulate", "cantilever_1m", "--modes", "81", "--duration", "0.002")[:2], 2)
    assert line == "strainbeam: error: --modes 81: the case has only 20 modes of the requested kind, 81 asked"


def test_empty_out_path_is_a_usage_error(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # before: '' wrote the results into the working directory
    line = one_line(*main("simulate", "cantilever_1m", "--duration", "0.002", "--out", "")[:2], 2)
    assert line == "strainbeam: error: argument --out: expected a path, got an empty one"
    assert list(tmp_path.iterdir()) == []


def test_every_option_of_every_command_with_bad_values(tmp_path):
    """NaN, inf, negative, zero, huge, empty, unwritable and special paths for every option the parser has
    (tests/cli/option_fuzz.py): none ends in a traceback, an internal error or exit 1, and every refusal is
    one line."""
    results = option_fuzz.fuzz(tmp_path)
    assert len(results) > 400
    broken = [(argv, code, err) for _, argv, code, err in results if option_fuzz.broken(code, err)]
    assert broken == []
    for _, argv, code, err in results:
        if code not in (0, -1):
            assert code in (2, 3), (argv, code, err)
            lines = err.splitlines()
            assert len(lines) == 1 and lines[0].startswith("strainbeam: error: "), (argv, err)


def test_case_guard_in_a_real_process(repo_root, tmp_path):
    """The same line from the installed entry point (no in-process state), for a FIFO nobody writes to."""
    fifo = tmp_path / "case.yaml"
    os.mkfifo(fifo)
    r = subprocess.run([sys.executable, "-m", "strainbeam_ros.cli", "modes", str(fifo)], cwd=repo_root,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and r.stderr == (f"strainbeam: error: {fifo}: is a FIFO, not a case file "
                                              f"(case files are regular files)\n")


@pytest.mark.parametrize("command", [["bag", "info"], ["view", "--save", "x.rrd"], ["plot", "--out", "p"]],
                         ids=["bag-info", "view", "plot"])
def test_fifo_in_a_bag_folder_is_refused_without_blocking(repo_root, tmp_path, command):
    bag = tmp_path / "bag"
    bag.mkdir()
    os.mkfifo(bag / "bag_0.mcap")  # before: `bag info` opened it and waited for a writer forever
    argv = command[:1] + [str(bag)] + command[1:] if command[0] != "bag" else command + [str(bag)]
    r = subprocess.run([sys.executable, "-m", "strainbeam_ros.cli", *argv], cwd=tmp_path, capture_output=True,
                       text=True, timeout=120)
    line = one_line(r.returncode, r.stderr, 2)
    assert line.endswith(f"{bag / 'bag_0.mcap'}: is not a regular file, not a bag file")


@pytest.mark.parametrize("argv, says", [
    (["--pace", "fast", "--realtime-priority", "50"], "--realtime-priority applies to --pace realtime only"),
    (["--pace", "realtime", "--realtime-priority", "99"], "expected a SCHED_FIFO priority from 1 to 98"),
    (["--pace", "realtime", "--realtime-priority", "x"], "expected a SCHED_FIFO priority from 1 to 98"),
], ids=["not-realtime", "99", "text"])
def test_realtime_priority_is_checked_before_any_process_starts(argv, says):
    code, err, _ = main("launch", "cantilever_1m", *argv)
    assert says in one_line(code, err, 2)
