"""tests/conftest.py's file lists (run-order hints beside the kernel warm-up) name files that exist: a
renamed test file would silently fall out of its place in the order."""
import importlib.util


def test_every_file_the_order_names_exists(repo_root):
    # by path: sys.modules["conftest"] is whichever conftest.py pytest imported last
    spec = importlib.util.spec_from_file_location("suite_conftest", repo_root / "tests" / "conftest.py")
    conftest = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(conftest)
    named = sorted(conftest.KERNEL_FREE) + list(conftest.LONGEST_FIRST)
    missing = [f for f in named if not (repo_root / f).is_file()]
    assert not missing, missing
    assert not set(conftest.KERNEL_FREE) & set(conftest.LONGEST_FIRST)
    assert len(set(conftest.LONGEST_FIRST)) == len(conftest.LONGEST_FIRST)
