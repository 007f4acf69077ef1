"""The case schema users lean on: docs/case_schema.md names exactly the keys the validator accepts, the
committed docs/case_schema.json is the JSON Schema generated from the same definition (config.SCHEMA),
every shipped case validates against it, and where it and the loader both judge a value they agree."""
from __future__ import annotations

import contextlib
import copy
import io
import json
import re
from pathlib import Path

import pytest

from strainbeam_ros import cli
from strainbeam_ros.config import ConfigError, _V, json_schema, json_schema_text, key_paths, load_tree

REPO = Path(__file__).resolve().parents[2]
DOC = REPO / "docs" / "case_schema.md"
COMMITTED = REPO / "docs" / "case_schema.json"
CASES = sorted((REPO / "config" / "cases").glob("*.yaml"))

try:  # only if it is installed: the project does not depend on it
    import jsonschema
except ImportError:  # pragma: no cover - depends on the environment
    jsonschema = None


# ---------------------------------------------------------------- a small JSON Schema checker

def check(schema: dict, value, path: str = "") -> list[str]:
    """Errors of `value` against the subset of JSON Schema json_schema() uses ([] = valid)."""
    errs: list[str] = []
    here = path or "(top)"
    if "anyOf" in schema:
        if all(check(s, value, path) for s in schema["anyOf"]):
            errs.append(f"{here}: matches none of anyOf")
    if "const" in schema and value != schema["const"]:
        errs.append(f"{here}: not {schema['const']!r}")
    t = schema.get("type")
    if t is not None:
        ok = {"object": isinstance(value, dict), "array": isinstance(value, list),
              "string": isinstance(value, str), "boolean": isinstance(value, bool), "null": value is None,
              "integer": isinstance(value, int) and not isinstance(value, bool),
              "number": isinstance(value, (int, float)) and not isinstance(value, bool)}[t]
        if not ok:
            return errs + [f"{here}: not of type {t}"]
    if "enum" in schema and value not in schema["enum"]:
        errs.append(f"{here}: not one of {schema['enum']}")
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        for k, bad in (("minimum", lambda lim: value < lim), ("maximum", lambda lim: value > lim),
                       ("exclusiveMinimum", lambda lim: value <= lim), ("exclusiveMaximum", lambda lim: value >= lim)):
            if k in schema and bad(schema[k]):
                errs.append(f"{here}: violates {k} {schema[k]}")
    if isinstance(value, str):
        if len(value) < schema.get("minLength", 0):
            errs.append(f"{here}: shorter than {schema['minLength']}")
        if "pattern" in schema and not re.search(schema["pattern"], value):
            errs.append(f"{here}: does not match {schema['pattern']}")
    if isinstance(value, list):
        if len(value) < schema.get("minItems", 0) or len(value) > schema.get("maxItems", len(value)):
            errs.append(f"{here}: wrong number of items ({len(value)})")
        if "items" in schema:
            for i, v in enumerate(value):
                errs += check(schema["items"], v, f"{path}.{i}" if path else str(i))
    if isinstance(value, dict):
        if len(value) < schema.get("minProperties", 0):
            errs.append(f"{here}: fewer than {schema['minProperties']} entries")
        for r in schema.get("required", ()):
            if r not in value:
                errs.append(f"{path + '.' if path else ''}{r}: required")
        props = schema.get("properties", {})
        extra = schema.get("additionalProperties", True)
        for k, v in value.items():
            p = f"{path}.{k}" if path else str(k)
            if k in props:
                errs += check(props[k], v, p)
            elif extra is False:
                errs.append(f"{p}: additional property")
            elif isinstance(extra, dict):
                errs += check(extra, v, p)
    return errs


def validate(tree) -> list[str]:
    if jsonschema is not None:
        v = jsonschema.Draft202012Validator(json_schema())
        return [".".join(map(str, e.absolute_path)) or "(top)" for e in v.iter_errors(tree)]
    return check(json_schema(), tree)


# ---------------------------------------------------------------- the documented keys

def doc_key_paths(text: str) -> list[str]:
    """The key paths of the YAML block under '## Schema' in docs/case_schema.md (`*` for a list entry or a
    user-chosen name; `{a, b}` values name sub-keys)."""
    block = text.split("## Schema", 1)[1].split("```yaml", 1)[1].split("```", 1)[0]
    stack: list[tuple[int, str]] = []  # (indent of the keys below, path)
    out = []
    for raw in block.splitlines():
        line = raw.split(" #", 1)[0].rstrip()
        if not line.strip():
            continue
        indent = len(line) - len(line.lstrip())
        body = line.strip()
        item = body.startswith("- ")
        if item:
            body, indent = body[2:], indent + 2
        m = re.match(r"([A-Za-z_<][A-Za-z0-9_ >]*):(.*)$", body)
        assert m, f"unparsed line of the schema block: {raw!r}"
        key, value = m.group(1), m.group(2).strip()
        key = "*" if key.startswith("<") else key
        while stack and stack[-1][0] >= indent:
            stack.pop()
        parent = stack[-1][1] if stack else ""
        if item:
            parent = f"{parent}.*" if parent else "*"
            stack.append((indent - 1, parent))
        path = f"{parent}.{key}" if parent else key
        if key != "*":  # `<name>:` stands for the user's names, not a key
            out.append(path)
        stack.append((indent, path))
        sub = re.fullmatch(r"\{([a-z_, ]+)\}", value)
        if sub:
            out += [f"{path}.{k.strip()}" for k in sub.group(1).split(",")]
    return out


def test_documented_keys_are_the_validators_keys():
    documented = doc_key_paths(DOC.read_text())
    accepted = key_paths()
    assert len(documented) == len(set(documented)), "a key documented twice"
    assert sorted(set(documented) - set(accepted)) == [], "documented but rejected as unknown"
    assert sorted(set(accepted) - set(documented)) == [], "accepted but not documented"
    assert "sensors.strain_gauges.*.noise_sigma" in documented  # the block the shipped cases use


def test_doc_parser_sees_a_missing_key():
    text = DOC.read_text().replace("      quantization: float >= 0", "      quantisation: float >= 0")
    paths = set(doc_key_paths(text))
    assert "sensors.strain_gauges.*.quantization" not in paths and "sensors.strain_gauges.*.quantisation" in paths


# ---------------------------------------------------------------- the JSON Schema

def test_committed_json_schema_is_the_generated_one():
    assert COMMITTED.read_text() == json_schema_text(), "regenerate: strainbeam schema > docs/case_schema.json"
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert cli.main(["schema"]) == 0
    assert out.getvalue() == COMMITTED.read_text()
    assert json.loads(out.getvalue())["$schema"] == "https://json-schema.org/draft/2020-12/schema"


@pytest.mark.parametrize("case", CASES, ids=lambda p: p.stem)
def test_shipped_cases_validate_against_the_json_schema(case):
    assert validate(load_tree(case)) == []


def _cantilever() -> dict:
    return load_tree(REPO / "config" / "cases" / "cantilever_1m.yaml")


def _aero() -> dict:
    return load_tree(REPO / "config" / "cases" / "hale_wing_aero.yaml")


def _put(tree: dict, dotted: str, value):
    node = tree
    parts = dotted.split(".")
    for p in parts[:-1]:
        node = node[int(p)] if isinstance(node, list) else node.setdefault(p, {})
    last = parts[-1]
    if value is _DELETE:
        del node[last]
    elif isinstance(node, list):
        node[int(last)] = value
    else:
        node[last] = value


_DELETE = object()

BAD = [  # (base, key, value, the loader's key path): each value breaks a rule both judge
    (_cantilever, "structure.elements", 0, "structure.elements"),
    (_cantilever, "structure.elements", 2.5, "structure.elements"),
    (_cantilever, "structure.boundary", "pinned", "structure.boundary"),
    (_cantilever, "structure.damping", -1, "structure.damping"),
    (_cantilever, "structure.gravity", [0, 0], "structure.gravity"),
    (_cantilever, "structure.frobnicate", 1, "structure.frobnicate"),
    (_cantilever, "name", "", "name"),
    (_cantilever, "name", _DELETE, "name"),
    (_cantilever, "transient.rho_inf", 1.5, "transient.rho_inf"),
    (_cantilever, "transient.dt", 0, "transient.dt"),
    (_cantilever, "transient.initial", "moving", "transient.initial"),
    (_cantilever, "static.tangent", "secant", "static.tangent"),
    (_cantilever, "modal.kinds", ["wobble"], "modal.kinds.0"),
    (_cantilever, "modal.count", 0, "modal.count"),
    (_cantilever, "loads.points.0.follower", 1, "loads.points.0.follower"),
    (_cantilever, "loads.points.0.s", "root", "loads.points.0.s"),
    (_cantilever, "loads.points.0.time.kind", "pulse", "loads.points.0.time.kind"),
    (_cantilever, "body.orientation", [1, 0, 0], "body.orientation"),
    (_aero, "aero.inflow_states", 11, "aero.inflow_states"),
    (_aero, "aero.reference_axis", -0.1, "aero.reference_axis"),
    (_aero, "aero.chord", _DELETE, "aero.chord"),
    (_aero, "aero.tip_loss", "yes", "aero.tip_loss"),
    (_aero, "aero.turbulence.seed", -1, "aero.turbulence.seed"),
    (_aero, "sensors.strain_gauges.0.name", "1st", "sensors.strain_gauges.0.name"),
    (_aero, "sensors.strain_gauges.0.direction", "+30", "sensors.strain_gauges.0.direction"),
    (_aero, "sensors.strain_gauges.0.poisson", 0.7, "sensors.strain_gauges.0.poisson"),
    (_aero, "sensors.strain_gauges.0.seed", -2, "sensors.strain_gauges.0.seed"),
    (_aero, "sensors.strain_gauges.0.noise_sigma", -1e-6, "sensors.strain_gauges.0.noise_sigma"),
    (_aero, "sensors.strain_gauges.0.colour", "red", "sensors.strain_gauges.0.colour"),
    (_aero, "sensors.strain_gauges.0.s", _DELETE, "sensors.strain_gauges.0.s"),
]


@pytest.mark.parametrize("base, key, value, where", BAD, ids=[f"{b[1]}=<deleted>" if b[2] is _DELETE else f"{b[1]}={b[2]!r}" for b in BAD])
def test_the_json_schema_and_the_loader_reject_the_same_values(base, key, value, where):
    tree = copy.deepcopy(base())
    _put(tree, key, value)
    errors = validate(tree)
    assert errors, f"the JSON Schema accepts {key}={value!r}"
    with pytest.raises(ConfigError) as e:
        _V("case.yaml").case(tree)
    assert e.value.key == where and "\n" not in str(e.value)  # the one-line key-path error stays


@pytest.mark.parametrize("key, value", [("structure.elements", 7), ("transient.rho_inf", 0.0),
                                         ("modal.count", None), ("loads.points.0.s", "tip"),
                                         ("loads.points.0.time.kind", "ramp")])
def test_the_json_schema_and_the_loader_accept_the_same_values(key, value):
    tree = copy.deepcopy(_cantilever())
    _put(tree, key, value)
    assert validate(tree) == []
    _V("case.yaml").case(tree)


# ---------------------------------------------------------------- every leaf, systematically

def _full_tree() -> dict:
    """A case with every block: the flap case plus loads, modal, body and outputs entries."""
    tree = load_tree(REPO / "config" / "cases" / "hale_wing_flap.yaml")
    tree["loads"] = {"points": [{"s": "tip", "force": [0, 0, 1]}],
                     "distributed": [{"s_start": 0.0, "s_end": 16.0, "force": [0, 0, 1]}],
                     "thrust": [{"name": "engine", "member": "wing", "s": 8.0, "direction": [0, 1, 0],
                                 "thrust": 10.0, "min_thrust": 0.0, "max_thrust": 100.0, "max_rate": 50.0,
                                 "time": {"kind": "ramp", "start": 0.0, "duration": 1.0}}]}
    tree["modal"] = {"count": 4}
    tree["body"] = {}
    tree["outputs"] = {"tip_member": "wing"}
    tree["aero"]["planform"] = [{"member": "wing", "chord": 1.0, "reference_axis": 0.5}]
    tree["aero"]["controls"] = [{"name": "roll", "surfaces": [{"surface": "flap", "gain": 1.0}],
                                 "min_deflection": -0.2, "max_deflection": 0.2}]
    tree["structure"]["point_masses"] = [{"name": "pod", "member": "wing", "s": "tip", "mass": 2.0,
                                          "offset": [0.0, 0.1, 0.0], "inertia": [0.02, 0.01, 0.01]}]
    return tree


def _leaves(sch=None, prefix=""):
    """(path with `*` for list entries / names, Leaf) of every value of the schema."""
    from strainbeam_ros.config import SCHEMA, Items, Leaf, Named

    sch = SCHEMA if sch is None else sch
    if isinstance(sch, Leaf):
        yield prefix, sch
    elif isinstance(sch, (Items, Named)):
        yield from _leaves(sch.sub, f"{prefix}.*")
    else:
        for k, v in sch.items():
            yield from _leaves(v, f"{prefix}.{k}" if prefix else k)


def _violations(js: dict) -> list:
    """Values that break one rule of a leaf's JSON Schema (a wrong type, a bound, a pattern)."""
    t = js.get("type")
    out = []
    if t in ("number", "integer"):
        out += ["x", True]
        if t == "integer":
            out.append(1.5)
        if "minimum" in js:
            out.append(js["minimum"] - 1)
        if "exclusiveMinimum" in js:
            out.append(js["exclusiveMinimum"])
        if "maximum" in js:
            out.append(js["maximum"] + 1)
        if "exclusiveMaximum" in js:
            out.append(js["exclusiveMaximum"])
    elif t == "string":
        out += [5]
        if "enum" in js:
            out.append("zzz")
        if "pattern" in js:
            out.append("1bad")
    elif t == "boolean":
        out += [1, "yes"]
    elif t == "array":
        n = js.get("minItems")
        out += ["x"]
        if n is not None:
            out += [[0.0] * (n + 1)]
        item_t = js.get("items", {}).get("type")
        out.append([{"a": 1}] * (n or 1) if item_t else ["x"])
    elif "anyOf" in js:
        out += ["root", -1] if any(s.get("const") == "tip" for s in js["anyOf"]) else [0, "x"]
    return out


# the loader judges these together with another key: leave that one out before breaking this one
_EXCLUSIVE = {"structure.sections.*.stiffness_matrix": "structure.sections.*.stiffness", "aero.density": "aero.altitude"}
_BASE_VALUE = {"structure.sections.*.stiffness_matrix": [[1e8, 0, 0, 0], [0, 1e4, 0, 0], [0, 0, 2e4, 0], [0, 0, 0, 4e6]],
               "aero.density": 0.0889}


def _concrete(tree: dict, path: str) -> str:
    """The path with `*` replaced by the first entry (list index 0, the first section name)."""
    node, parts = tree, []
    for p in path.split("."):
        if p == "*":
            p = "0" if isinstance(node, list) else next(iter(node))
        parts.append(p)
        node = node[int(p)] if isinstance(node, list) else node.get(p, {})
    return ".".join(parts)


def _leaf_cases():
    for path, leaf in _leaves():
        for v in _violations(leaf.json):
            yield pytest.param(path, leaf.json, v, id=f"{path}={v!r}")


@pytest.mark.parametrize("path, js, value", list(_leaf_cases()))
def test_every_leaf_rule_of_the_json_schema_is_the_loaders(path, js, value):
    """For every value of the schema and every rule its JSON Schema states, a value breaking that rule is
    rejected by both, and the loader's one-line error names that key (or an entry of it)."""
    tree = copy.deepcopy(_full_tree())
    if path in _EXCLUSIVE:
        _put(tree, _concrete(tree, _EXCLUSIVE[path]), _DELETE)
        _put(tree, _concrete(tree, path), copy.deepcopy(_BASE_VALUE[path]))
        assert validate(tree) == []
        _V("case.yaml").case(tree)
    key = _concrete(tree, path)
    _put(tree, key, value)
    assert validate(tree), f"the JSON Schema accepts {key}={value!r}"
    with pytest.raises(ConfigError) as e:
        _V("case.yaml").case(tree)
    assert e.value.key == key or e.value.key.startswith(key + "."), (key, str(e.value))


def test_the_full_tree_is_valid_for_both():
    tree = _full_tree()
    assert validate(tree) == []
    _V("case.yaml").case(tree)
    assert {p for p, _ in _leaves()} == {p for p in key_paths() if not any(
        q.startswith(p + ".") for q in key_paths())}


def _edge_cases():
    for path, leaf in _leaves():
        js = leaf.json
        for bound in ("minimum", "maximum"):
            if bound in js and js.get("type") in ("number", "integer"):
                yield pytest.param(path, js[bound], id=f"{path}={js[bound]!r}")


@pytest.mark.parametrize("path, value", list(_edge_cases()))
def test_every_inclusive_bound_of_the_json_schema_is_accepted_by_the_loader(path, value):
    """The other direction: a JSON Schema looser than the loader would let an editor pass what loading refuses."""
    tree = copy.deepcopy(_full_tree())
    _put(tree, _concrete(tree, path), value)
    assert validate(tree) == []
    _V("case.yaml").case(tree)
