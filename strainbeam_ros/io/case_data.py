"""The run's case inside the bag (rosbag2 `custom_data`), so a bag opens anywhere.

A bag carries three custom_data keys (strings, as rosbag2's custom_data is a string map):

    case        the case as it was named at recording time (a name or a path; informative only)
    overrides   the --set overrides, a JSON list (informative: they are already in case_yaml)
    case_yaml   the resolved case: the case file's YAML tree with the overrides applied, as YAML text

`view`, `plot` (and anything else that rebuilds geometry or modes from a bag) read `case_yaml`,
never the path, so a bag copied to another folder or machine needs neither the recording's working
directory nor the project's config/cases.  Bags written before case_yaml existed fall back to the
`case` name/path (found only where it was recorded).
"""
from __future__ import annotations

import json
import tempfile
from pathlib import Path

import yaml

CASE_KEY, OVERRIDES_KEY, CASE_YAML_KEY = "case", "overrides", "case_yaml"


def resolved_case_yaml(case_ref, overrides=()) -> str:
    """The case file `case_ref` (a path, or a bare name in config/cases) with `overrides` applied, as YAML
    text (comments dropped; floats written with repr, so they read back bit for bit).  Raises
    config.ConfigError."""
    from ..config import load_tree, resolve_case_path

    tree = load_tree(resolve_case_path(case_ref), [o for o in overrides if o])
    return yaml.safe_dump(tree, sort_keys=False, allow_unicode=True)


def case_custom_data(case_ref, overrides=()) -> dict[str, str]:
    """custom_data for a bag of a run of `case_ref` with `overrides`: name, overrides and the resolved text.
    Raises config.ConfigError if the case cannot be read (the caller decides whether that is fatal)."""
    ov = [str(o) for o in overrides if o]
    return {CASE_KEY: str(case_ref), OVERRIDES_KEY: json.dumps(ov), CASE_YAML_KEY: resolved_case_yaml(case_ref, ov)}


def case_from_yaml(text: str, where: str):
    """A validated Case from resolved YAML text; errors name `where` (e.g. the bag)."""
    from ..config import ConfigError, load_case

    # the validator reads files; the text goes through a private temporary file named after the case
    try:
        name = (yaml.safe_load(text) or {}).get("name") or "case"
    except (yaml.YAMLError, AttributeError):
        name = "case"
    with tempfile.TemporaryDirectory(prefix="strainbeam_case_") as d:
        f = Path(d) / f"{Path(str(name)).name or 'case'}.yaml"
        f.write_text(text, encoding="utf-8")
        try:
            return load_case(f)
        except ConfigError as e:
            raise ConfigError(where, e.key, e.message) from None


def case_from_meta(meta: dict, case=None, overrides=(), where: str = "bag custom_data case_yaml"):
    """The run's case: `case` (+ overrides) if given; else the bag's resolved `case_yaml`; else the
    bag's `case` name/path (+ its `overrides`), for bags written before case_yaml; None without any."""
    from ..config import load_case, resolve_case_path

    if case:
        return load_case(resolve_case_path(case), [o for o in overrides if o])
    text = meta.get(CASE_YAML_KEY)
    if text:
        return case_from_yaml(text, where)
    name = meta.get(CASE_KEY) or meta.get("strainbeam.case")
    if not name:
        return None
    ov = []
    raw = meta.get(OVERRIDES_KEY) or meta.get("strainbeam.overrides") or ""
    if raw:
        try:
            parsed = json.loads(raw)
            ov = [str(x) for x in parsed] if isinstance(parsed, list) else [str(parsed)]
        except json.JSONDecodeError:
            ov = [raw]
    return load_case(resolve_case_path(name), [o for o in ov if o])


__all__ = ["CASE_KEY", "CASE_YAML_KEY", "OVERRIDES_KEY", "case_custom_data", "case_from_meta", "case_from_yaml",
           "resolved_case_yaml"]
