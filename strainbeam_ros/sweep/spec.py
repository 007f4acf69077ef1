"""Sweep specs: a YAML file -> the points of a sweep, each one task.

    name: hale_flutter_vs_pitch
    case: hale_wing_aero                  # a case file (relative to the spec) or a name in config/cases
    set: [aero.inflow_states=6]           # --set overrides for every point (optional)
    run:                                  # the kind of run and its options (docs/sweeps.md)
      kind: flutter                       # modes | static | flutter | simulate
      about: deformed
      speeds: {start: 15, stop: 35, num: 21}
    parameters:                           # crossed with each other (a grid) unless they share a group
      - key: structure.members.0.root.pitch
        units: deg                        # the values are degrees; the case gets radians
        range: {start: 0, stop: 5, num: 6}
      - key: aero.turbulence.seed
        random: {seed: 2026, count: 64, integers: [0, 1000000]}

A parameter's values come from `values: [...]`, `range: {start, stop, num}` (evenly spaced, both ends
included) or `random: {seed, count, integers: [low, high) | uniform: [low, high] | normal: [mean, std]}`
(numpy's default generator seeded with `seed`: the same spec draws the same values).  Parameters
with the same `group` are zipped (equal lengths), the groups crossed.

Each point is the base case with the spec's `set` and the point's values applied through the same
`--set` mechanism as the CLI (config.apply_override), validated, and carried as YAML text (the
resolved case, as a bag's `case_yaml`), so a worker never reads the case folder.  The point's hash
is over that text, the kind and the run options: a re-run skips the points whose hash is done.
"""
from __future__ import annotations

import hashlib
import itertools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

KINDS = ("modes", "static", "flutter", "simulate")
SIMULATE_OUTPUTS = ("tip", "lco", "gauges")


class SpecError(Exception):
    """A bad sweep spec: one line, ``<file>: <key>: <what is wrong>``."""

    def __init__(self, file, key: str, message: str):
        self.file, self.key, self.message = str(file), key, message
        super().__init__(f"{self.file}: {key}: {message}" if key else f"{self.file}: {message}")


@dataclass(frozen=True)
class Parameter:
    key: str
    values: tuple  # as the case gets them (SI, radians)
    units: str = ""  # "deg": given in degrees in the spec, shown in degrees in plots
    random: bool = False
    group: str | None = None


@dataclass(frozen=True)
class Point:
    index: int
    params: dict  # parameter key -> the value the case got
    overrides: tuple[str, ...]  # the spec's `set` and the point's values, as --set assignments
    case_yaml: str
    kind: str
    options: dict
    hash: str


@dataclass(frozen=True)
class Spec:
    file: str
    name: str
    case_path: Path
    base_overrides: tuple[str, ...]
    kind: str
    options: dict
    parameters: tuple[Parameter, ...]
    text: str  # the spec file as written
    description: str = ""
    points: tuple[Point, ...] = field(default=(), repr=False)


def _num(v, file, key, *, integer=False, positive=False, nonneg=False):
    if isinstance(v, bool) or not isinstance(v, (int, float)) or (integer and not isinstance(v, int)):
        raise SpecError(file, key, f"expected {'an integer' if integer else 'a number'}, got {v!r}")
    if not math.isfinite(v):
        raise SpecError(file, key, f"must be finite, got {v!r}")
    if positive and v <= 0:
        raise SpecError(file, key, f"must be positive, got {v!r}")
    if nonneg and v < 0:
        raise SpecError(file, key, f"must be >= 0, got {v!r}")
    return v


def _mapping(v, file, key, allowed, required=()):
    if not isinstance(v, dict):
        raise SpecError(file, key, f"expected a mapping, got {type(v).__name__}")
    for k in v:
        if k not in allowed:
            raise SpecError(file, f"{key}.{k}" if key else str(k), "unknown key")
    for k in required:
        if k not in v:
            raise SpecError(file, f"{key}.{k}" if key else k, "missing")
    return v


def _range(v, file, key):
    _mapping(v, file, key, ("start", "stop", "num"), ("start", "stop", "num"))
    a = _num(v["start"], file, f"{key}.start")
    b = _num(v["stop"], file, f"{key}.stop")
    n = _num(v["num"], file, f"{key}.num", integer=True, positive=True)
    if n == 1:
        return (float(a),)
    return tuple(float(a + (b - a) * i / (n - 1)) for i in range(n))


def _random(v, file, key):
    import numpy as np

    _mapping(v, file, key, ("seed", "count", "integers", "uniform", "normal"), ("seed", "count"))
    seed = _num(v["seed"], file, f"{key}.seed", integer=True, nonneg=True)
    count = _num(v["count"], file, f"{key}.count", integer=True, positive=True)
    kinds = [k for k in ("integers", "uniform", "normal") if k in v]
    if len(kinds) != 1:
        raise SpecError(file, key, "needs exactly one of integers: [low, high], uniform: [low, high], "
                                   "normal: [mean, std]")
    kind = kinds[0]
    pair = v[kind]
    if not isinstance(pair, list) or len(pair) != 2:
        raise SpecError(file, f"{key}.{kind}", f"expected a list of two numbers, got {pair!r}")
    lo = _num(pair[0], file, f"{key}.{kind}.0", integer=kind == "integers")
    hi = _num(pair[1], file, f"{key}.{kind}.1", integer=kind == "integers", nonneg=kind == "normal")
    if kind != "normal" and hi <= lo:
        raise SpecError(file, f"{key}.{kind}", f"needs low < high, got {pair!r}")
    rng = np.random.default_rng(seed)
    if kind == "integers":
        return tuple(int(x) for x in rng.integers(lo, hi, size=count))
    if kind == "uniform":
        return tuple(float(x) for x in rng.uniform(lo, hi, size=count))
    return tuple(float(x) for x in rng.normal(lo, hi, size=count))


def _parameter(raw, file, key) -> Parameter:
    _mapping(raw, file, key, ("key", "values", "range", "random", "units", "group"), ("key",))
    name = raw["key"]
    if not isinstance(name, str) or not name:
        raise SpecError(file, f"{key}.key", f"expected a dotted case key (as --set takes), got {name!r}")
    sources = [k for k in ("values", "range", "random") if k in raw]
    if len(sources) != 1:
        raise SpecError(file, key, f"{name}: needs exactly one of values, range, random")
    src = sources[0]
    if src == "values":
        vals = raw["values"]
        if not isinstance(vals, list) or not vals:
            raise SpecError(file, f"{key}.values", "expected a non-empty list")
        values = tuple(vals)
    elif src == "range":
        values = _range(raw["range"], file, f"{key}.range")
    else:
        values = _random(raw["random"], file, f"{key}.random")
    units = raw.get("units", "")
    if units not in ("", "deg"):
        raise SpecError(file, f"{key}.units", f"expected deg (or nothing), got {units!r}")
    if units == "deg":
        for i, x in enumerate(values):
            _num(x, file, f"{key}.{src}.{i}")
        values = tuple(math.radians(x) for x in values)
    group = raw.get("group")
    if group is not None and not isinstance(group, str):
        raise SpecError(file, f"{key}.group", f"expected a name, got {group!r}")
    return Parameter(name, values, units, src == "random", group)


def _speeds(v, file, key):
    if isinstance(v, dict):
        s = _range(v, file, key)
    elif isinstance(v, list) and len(v) >= 2:
        s = tuple(float(_num(x, file, f"{key}.{i}", positive=True)) for i, x in enumerate(v))
    else:
        raise SpecError(file, key, "expected {start, stop, num} or a list of at least two speeds")
    if len(s) < 2 or any(b <= a for a, b in zip(s, s[1:])) or s[0] <= 0:
        raise SpecError(file, key, "needs at least two positive, increasing speeds")
    return list(s)


def _run(raw, file) -> tuple[str, dict]:
    """The run kind and its options, normalized (defaults filled in, so the hash sees them)."""
    if not isinstance(raw, dict) or "kind" not in raw:
        raise SpecError(file, "run.kind", "missing (one of modes, static, flutter, simulate)")
    kind = raw["kind"]
    if kind == "trim":
        raise SpecError(file, "run.kind", "trim runs are not available yet")
    if kind not in KINDS:
        raise SpecError(file, "run.kind", f"expected one of {', '.join(KINDS)}, got {kind!r}")
    allowed = {"modes": ("count", "about"), "static": ("modes", "about"),
               "flutter": ("speeds", "modes", "about"),
               "simulate": ("duration", "dt", "modes", "about", "aero", "outputs", "settle")}[kind]
    _mapping(raw, file, "run", ("kind",) + allowed)
    o: dict[str, Any] = {}
    about = raw.get("about")
    if about is not None and about not in ("undeformed", "deformed"):
        raise SpecError(file, "run.about", f"expected undeformed or deformed, got {about!r}")
    o["about"] = about
    if kind == "modes":
        o["count"] = _num(raw.get("count", 10), file, "run.count", integer=True, positive=True)
    else:
        m = raw.get("modes")
        o["modes"] = None if m is None else _num(m, file, "run.modes", integer=True, nonneg=True)
    if kind == "flutter":
        o["speeds"] = None if raw.get("speeds") is None else _speeds(raw["speeds"], file, "run.speeds")
    if kind == "simulate":
        for k in ("duration", "dt", "settle"):
            v = raw.get(k)
            o[k] = None if v is None else float(_num(v, file, f"run.{k}", positive=k != "settle", nonneg=True))
        aero = raw.get("aero", "node")
        if aero not in ("node", "embedded"):
            raise SpecError(file, "run.aero", f"expected node or embedded, got {aero!r}")
        o["aero"] = aero
        outs = raw.get("outputs", list(SIMULATE_OUTPUTS))
        if not isinstance(outs, list) or not outs or any(x not in SIMULATE_OUTPUTS for x in outs):
            raise SpecError(file, "run.outputs", f"expected a list of {', '.join(SIMULATE_OUTPUTS)}, got {outs!r}")
        o["outputs"] = sorted(set(outs), key=SIMULATE_OUTPUTS.index)
    return kind, o


def _combinations(params: tuple[Parameter, ...], file) -> list[dict]:
    """The points' parameter values: groups zipped, then crossed (first parameter slowest)."""
    blocks: list[list[Parameter]] = []
    seen: dict[str, list[Parameter]] = {}
    for p in params:
        if p.group is None:
            blocks.append([p])
        elif p.group in seen:
            if len(seen[p.group][0].values) != len(p.values):
                raise SpecError(file, "parameters", f"group {p.group!r}: {p.key} has {len(p.values)} values, "
                                                    f"{seen[p.group][0].key} {len(seen[p.group][0].values)}")
            seen[p.group].append(p)
        else:
            seen[p.group] = [p]
            blocks.append(seen[p.group])
    axes = [[{q.key: q.values[i] for q in b} for i in range(len(b[0].values))] for b in blocks]
    out = []
    for combo in itertools.product(*axes):
        d: dict = {}
        for part in combo:
            d.update(part)
        out.append(d)
    return out


def _assignment(key: str, value) -> str:
    # JSON is YAML flow syntax; floats in repr, so the case gets the value bit for bit
    return f"{key}={json.dumps(value)}"


def point_hash(case_yaml: str, kind: str, options: dict) -> str:
    blob = json.dumps({"kind": kind, "options": options, "case": case_yaml}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()


def load_spec(path) -> Spec:
    """Read and validate a spec and expand its points (every point's case validated).  Raises SpecError
    or config.ConfigError (one line)."""
    from ..config import ConfigError, _parse_yaml, load_case, load_tree, resolve_case_path

    file = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SpecError(file, "", "no such sweep spec") from None
    except (OSError, UnicodeDecodeError) as e:
        raise SpecError(file, "", f"cannot read: {getattr(e, 'strerror', None) or e}") from None
    raw = _parse_yaml(text, file)  # the case files' loader: 1.0e4 is a number, duplicate keys are errors
    _mapping(raw, file, "", ("name", "description", "case", "set", "run", "parameters"), ("case", "run"))
    name = raw.get("name") or Path(path).stem
    case_ref = raw["case"]
    if not isinstance(case_ref, str) or not case_ref:
        raise SpecError(file, "case", f"expected a case file or name, got {case_ref!r}")
    local = Path(path).resolve().parent / case_ref
    case_path = local if local.is_file() else resolve_case_path(case_ref)
    base = raw.get("set") or []
    if not isinstance(base, list) or any(not isinstance(s, str) for s in base):
        raise SpecError(file, "set", "expected a list of KEY=VALUE strings")
    kind, options = _run(raw["run"], file)
    plist = raw.get("parameters") or []
    if not isinstance(plist, list):
        raise SpecError(file, "parameters", "expected a list")
    params = tuple(_parameter(p, file, f"parameters.{i}") for i, p in enumerate(plist))
    keys = [p.key for p in params]
    dup = {k for k in keys if keys.count(k) > 1}
    if dup:
        raise SpecError(file, "parameters", f"{sorted(dup)[0]} appears twice")
    points = []
    for i, values in enumerate(_combinations(params, file)):
        ov = tuple(base) + tuple(_assignment(k, v) for k, v in values.items())
        tree = load_tree(case_path, ov)
        try:
            load_case(case_path, ov)  # validation: a bad grid value is reported before anything runs
        except ConfigError as e:
            raise ConfigError(e.file, e.key, f"{e.message} (sweep {file}, point {i})") from None
        case_yaml = yaml.safe_dump(tree, sort_keys=False, allow_unicode=True)
        points.append(Point(i, dict(values), ov, case_yaml, kind, options, point_hash(case_yaml, kind, options)))
    return Spec(file, str(name), case_path, tuple(base), kind, options, params, text,
                str(raw.get("description") or ""), tuple(points))
