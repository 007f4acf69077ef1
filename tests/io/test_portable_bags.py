"""A bag carries its case (the resolved YAML text, overrides applied), not a path relative to where it
was recorded: a bag copied to another folder opens with its case from another working directory after
the case file it was made from is gone."""
import os
import shutil
import subprocess
import sys

import pytest

from ros_required import require_ros

require_ros()

from strainbeam_ros.config import ConfigError, load_case, resolve_case_path  # noqa: E402
from strainbeam_ros.io import beam_run  # noqa: E402
from strainbeam_ros.io.case_data import case_from_meta, resolved_case_yaml  # noqa: E402

CLI = [sys.executable, "-m", "strainbeam_ros.cli"]
OVERRIDE = "structure.members.0.elements=6"  # visible in the case read back: 13 nodes, not 41


def _env():
    return dict(os.environ, OPENBLAS_NUM_THREADS="1", ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")


@pytest.fixture(scope="module")
def copied(tmp_path_factory):
    """simulate --out with a relative case path in one folder; the case file then deleted and the bag
    copied elsewhere.  Returns (copied bag, the original case file text)."""
    root = tmp_path_factory.mktemp("portable")
    rec = root / "recording"
    (rec / "cases").mkdir(parents=True)
    original = resolve_case_path("cantilever_1m").read_text()
    (rec / "cases" / "beam_here.yaml").write_text(original.replace("name: cantilever_1m", "name: beam_here"))
    r = subprocess.run(CLI + ["simulate", "cases/beam_here.yaml", "--duration", "0.01", "--set", OVERRIDE,
                              "--out", "out"], cwd=rec, env=_env(), capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    expected = resolved_case_yaml(rec / "cases" / "beam_here.yaml", [OVERRIDE])
    shutil.copytree(rec / "out" / "bag", root / "elsewhere" / "copied")
    shutil.rmtree(rec)  # neither the case file nor the recording's folder exists any more
    (root / "other_cwd").mkdir()
    return root / "elsewhere" / "copied", expected, root / "other_cwd"


def test_the_bag_carries_the_resolved_case_text(copied):
    bag, expected, _ = copied
    meta = beam_run.bag_custom_data(bag)
    assert meta["case"] == "cases/beam_here.yaml"  # as named at recording time: informative only
    assert meta["case_yaml"] == expected
    assert "elements: 6" in meta["case_yaml"]


def test_a_copied_bag_loads_its_case_from_another_working_directory(copied, monkeypatch):
    bag, _, cwd = copied
    monkeypatch.chdir(cwd)
    run = beam_run.load_run(bag)
    assert run.case is not None and run.case.name == "beam_here"
    assert run.case.structure.members[0].elements == 6  # the override travelled too
    assert run.n_nodes == 13  # 2 nodes per element + 1
    ref, what = beam_run.reference_tip(run)
    assert what == "undeformed"  # measured from the case's undeformed tip, not from the first sample


def test_plot_modes_and_view_of_a_copied_bag_from_another_directory(copied):
    bag, _, cwd = copied
    r = subprocess.run(CLI + ["plot", str(bag), "--out", "figs", "--kinds", "modes", "tip_displacement",
                              "--about", "undeformed", "--modes", "2"],
                       cwd=cwd, env=_env(), capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert (cwd / "figs" / "modes.png").stat().st_size > 0  # modes need the case: it came from the bag
    assert "skipped" not in r.stdout
    r = subprocess.run(CLI + ["view", str(bag), "--save", "v.rrd"], cwd=cwd, env=_env(), capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert (cwd / "v.rrd").stat().st_size > 0


def test_an_older_bag_naming_only_a_path_still_names_the_missing_file(tmp_path):
    """Bags written before case_yaml: the name is used, and a missing file is a clear error."""
    with pytest.raises(ConfigError, match="no such case file"):
        case_from_meta({"case": str(tmp_path / "gone.yaml"), "overrides": "[]"})
    assert case_from_meta({"case": "cantilever_1m", "overrides": '["structure.members.0.elements=4"]'}) \
        .structure.members[0].elements == 4
    assert case_from_meta({}) is None


def test_an_explicit_case_wins_over_the_carried_one(copied):
    meta = beam_run.bag_custom_data(copied[0])
    case = case_from_meta(meta, "cantilever_1m")
    assert case.name == "cantilever_1m" and case.structure.members[0].elements == \
        load_case(resolve_case_path("cantilever_1m")).structure.members[0].elements
