"""Case files: YAML -> validated `core.model.Case`.

    case = load_case("config/cases/cantilever_1m.yaml", ["structure.elements=10"])

Every problem is reported as a `ConfigError` whose text is one line,
``<file>: <dotted.key>: <what is wrong>`` (file-level problems, such as a
missing file or a YAML syntax error, put the file position or nothing in the
key's place).  The schema is documented in docs/case_schema.md.

`--set dotted.key=value` overrides are applied to the raw YAML tree before
validation; values are parsed as YAML (``10``, ``1e-3``, ``[0, 0, 10]``,
``tip``); list entries are addressed by their 0-based index
(``loads.points.0.force=[0,0,10]``).  Only keys of the schema can be set.
"""
from __future__ import annotations

import dataclasses
import math
import os
import re
import stat
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any, Iterable

import numpy as np
import yaml

from .core.aero.atmosphere import isa_density
from .core.sensors import GaugeSpec
from .core.model import (
    STRAIN_NAMES,
    Aero,
    BodyInitial,
    Control,
    ControlSurface,
    Case,
    DistributedLoad,
    Gust,
    Member,
    Turbulence,
    ModalSettings,
    PointLoad,
    PointMass,
    Section,
    StaticSettings,
    Thrust,
    Structure,
    TimeFunction,
    TransientSettings,
)

__all__ = ["ConfigError", "load_case", "resolve_case_path", "apply_override", "SCHEMA", "json_schema", "key_paths"]


class ConfigError(Exception):
    """A case-file problem; ``str(err)`` is one line ``<file>: <key>: <message>``."""

    def __init__(self, file: str | os.PathLike, key: str, message: str):
        self.file = str(file)
        self.key = key
        self.message = " ".join(str(message).split())  # one line, always
        super().__init__(str(self))

    def __str__(self) -> str:
        if self.key:
            return f"{self.file}: {self.key}: {self.message}"
        return f"{self.file}: {self.message}"


# --------------------------------------------------------------------------------------
# Resource limits (docs/case_schema.md, "Limits").  An input beyond one is refused in one line that
# names the limit and the environment variable raising it, before anything large is allocated or a
# long loop starts.  Environment variables, not case keys: they are the machine's business, not the case's.
# --------------------------------------------------------------------------------------

LIMIT_DEFAULTS: dict[str, float] = {
    "case_bytes": 1 << 20,       # a case file is a few kB; /dev/zero or a log file is not a case
    "elements": 2000,            # all members together: 8000 strain DOF, ~12 GB of dense matrices
    "steps": 1_000_000,          # simulate: duration / dt
    "speeds": 1000,              # flutter --speeds N
    "memory_fraction": 0.5,      # of the machine's memory (cgroup limit if lower) an estimate may reach
}
LIMIT_ENV = {"case_bytes": "STRAINBEAM_MAX_CASE_BYTES", "elements": "STRAINBEAM_MAX_ELEMENTS",
             "steps": "STRAINBEAM_MAX_STEPS", "speeds": "STRAINBEAM_MAX_SPEEDS",
             "memory_fraction": "STRAINBEAM_MEMORY_FRACTION"}
# peak of `modes`/`static`/`simulate` measured at 1000 and 2000 strain DOF: about 20 dense n x n float64
# arrays (mass, stiffness, tangents, the eigensolver's work arrays); 24 leaves a margin
DENSE_MATRICES = 24


def resource_limit(name: str) -> float:
    """The limit `name` (LIMIT_DEFAULTS), or its environment variable's value.  Raises ConfigError."""
    env, default = LIMIT_ENV[name], LIMIT_DEFAULTS[name]
    text = os.environ.get(env, "").strip()
    if not text:
        return default
    fraction = name == "memory_fraction"
    try:
        v = float(text) if fraction else int(text)
    except ValueError:
        v = None
    if v is None or not math.isfinite(v) or v <= 0 or (fraction and v > 1):
        want = "a number in (0, 1]" if fraction else "a positive integer"
        raise ConfigError(env, "", f"expected {want}, got {_short(text)}")
    return v


def machine_memory() -> int:
    """Bytes of memory this process may use: physical memory, or the cgroup's limit if lower."""
    total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    try:
        text = Path("/sys/fs/cgroup/memory.max").read_text().strip()
        if text.isdigit():
            total = min(total, int(text))
    except OSError:
        pass
    return int(total)


def _gb(n: float) -> str:
    return f"{n / 1e9:.3g} GB"


def check_memory(need_bytes: float, what: str, file: str, key: str) -> None:
    """Refuse (ConfigError at `key`) an estimated `need_bytes` beyond memory_fraction of the machine."""
    frac = resource_limit("memory_fraction")
    total = machine_memory()
    if need_bytes > frac * total:
        raise ConfigError(file, key, f"{what} needs an estimated {_gb(need_bytes)} of memory, more than "
                                     f"{frac:g} of this machine's {_gb(total)} "
                                     f"({LIMIT_ENV['memory_fraction']} raises the fraction)")


def case_dof(case: Case) -> int:
    """Unknowns of the dense matrices: 4 strains per element and the rigid body's (the inflow states'
    block is block-diagonal per strip, so they add only linearly)."""
    elements = sum(m.elements for m in case.structure.members)
    return 4 * elements + (10 if case.structure.boundary == "free" else 0)


def _check_resources(case: Case, file: str) -> None:
    elements = sum(m.elements for m in case.structure.members)
    limit = int(resource_limit("elements"))
    if elements > limit:
        key = "structure.elements" if len(case.structure.members) == 1 or len(
            {m.elements for m in case.structure.members}) == 1 else "structure.members"
        raise ConfigError(file, key, f"{elements} elements in total exceed the limit of {limit} "
                                     f"({LIMIT_ENV['elements']}=N raises it)")
    n = case_dof(case)
    check_memory(DENSE_MATRICES * 8.0 * n * n, f"the model's {n} DOF ({DENSE_MATRICES} dense {n}x{n} matrices)",
                 file, "structure.elements")


# --------------------------------------------------------------------------------------
# The schema: every key a case may have, the type and range of each value, which keys are required.
# A Block is a mapping with these fixed keys (and its required ones); Named(sub) a mapping with
# user-chosen keys; Items(sub) a list of `sub`; a Leaf a value, with its JSON Schema (`json_schema()`,
# committed as docs/case_schema.json).  The builders below check the same ranges (and what JSON Schema
# cannot say: cross-key rules, stations on the beam, names that must exist) with one-line key-path errors.
# --------------------------------------------------------------------------------------

class Leaf:
    def __init__(self, **json):
        self.json = json

    def __repr__(self) -> str:  # pragma: no cover - debugging aid
        return f"Leaf({self.json})"


class Block(dict):
    def __init__(self, keys: dict, required: Iterable[str] = ()):
        super().__init__(keys)
        self.required = tuple(required)
        assert set(self.required) <= set(keys), self.required


class Named:
    def __init__(self, sub):
        self.sub = sub


class Items:
    def __init__(self, sub):
        self.sub = sub


BOUNDARIES = ("clamped", "free")
TIME_KINDS = ("constant", "sine", "step", "ramp", "hat")
THRUST_TIME_KINDS = ("constant", "step", "ramp")  # a thrust schedule goes from 0 to `thrust`, never below 0
SYMMETRIES = ("any", "symmetric", "antisymmetric")
ABOUTS = ("undeformed", "deformed")
TANGENTS = ("full", "constant")
INITIALS = ("rest", "static", "trim")
DIRECTIONS = ("axial", "+45", "-45")
GAUGE_NAME = r"^[A-Za-z][A-Za-z0-9_]*$"


def _vec(n: int) -> Leaf:
    return Leaf(type="array", items={"type": "number"}, minItems=n, maxItems=n)


NUM = Leaf(type="number")
POS = Leaf(type="number", exclusiveMinimum=0)
NONNEG = Leaf(type="number", minimum=0)
INT1 = Leaf(type="integer", minimum=1)
INT0 = Leaf(type="integer", minimum=0)
STR = Leaf(type="string")
BOOL = Leaf(type="boolean")
VEC2, VEC3, VEC4 = _vec(2), _vec(3), _vec(4)
STATION = Leaf(anyOf=[{"type": "number", "minimum": 0}, {"const": "tip"}])  # arc length from the root, or "tip"
LEAF = STR  # kept for callers of the key-only schema


def _enum(values) -> Leaf:
    return Leaf(type="string", enum=list(values))


_TIME = Block({"kind": _enum(TIME_KINDS), "frequency": NUM, "phase": NUM, "start": NUM, "duration": NONNEG})
_STRAINS = Block({name: POS for name in STRAIN_NAMES}, required=STRAIN_NAMES)
_INERTIA = Block({"torsion": NONNEG, "flat_bending": NONNEG, "edge_bending": NONNEG})

SCHEMA: Block = Block({
    "name": Leaf(type="string", minLength=1),
    "description": STR,
    "structure": Block({
        "boundary": _enum(BOUNDARIES),
        "elements": INT1,
        "damping": NONNEG,
        "gravity": VEC3,
        "sections": Named(Block({
            "stiffness": _STRAINS,
            "stiffness_matrix": Leaf(type="array", items=VEC4.json, minItems=4, maxItems=4),
            "mass": POS,
            "cg": VEC2,
            "inertia": _INERTIA,
        }, required=("mass",))),
        "members": Items(Block({
            "name": STR,
            "length": POS,
            "section": STR,
            "elements": INT1,
            # hung from B: position, sweep, dihedral, pitch; hung from another member: member, s, position (in
            # the parent's local frame at s), orientation (one of the three forms)
            "root": Block({"position": VEC3, "sweep": NUM, "dihedral": NUM, "pitch": NUM, "member": STR, "s": STATION,
                           "orientation": Block({"quaternion": VEC4, "euler": VEC3,
                                                 "axis_angle": Block({"axis": VEC3, "angle": NUM})})}),
            "initial_strain": VEC4,
        }, required=("name", "length", "section"))),
        "point_masses": Items(Block({
            "name": STR, "member": STR, "s": STATION, "mass": NONNEG, "offset": VEC3,
            # principal values about w_x, w_y, w_z, or the full symmetric 3x3 tensor in w
            "inertia": Leaf(anyOf=[{"type": "array", "items": {"type": "number", "minimum": 0},
                                    "minItems": 3, "maxItems": 3},
                                   {"type": "array", "items": VEC3.json, "minItems": 3, "maxItems": 3}]),
        }, required=("name", "s", "mass"))),
    }, required=("sections", "members")),
    "loads": Block({
        "points": Items(Block({
            "name": STR, "member": STR, "s": STATION, "force": VEC3, "moment": VEC3,
            "follower": BOOL, "time": _TIME,
        }, required=("s",))),
        "distributed": Items(Block({
            "name": STR, "member": STR, "s_start": STATION, "s_end": STATION, "force": VEC3,
            "moment": VEC3, "follower": BOOL, "time": _TIME,
        })),
        # engines: a follower force along `direction` (unit, in w) at a station, commanded at run time
        "thrust": Items(Block({
            "name": Leaf(type="string", pattern=GAUGE_NAME), "member": STR, "s": STATION, "direction": VEC3,
            "thrust": NUM, "min_thrust": NUM, "max_thrust": NUM, "max_rate": POS,
            "time": Block({"kind": _enum(THRUST_TIME_KINDS), "start": NUM, "duration": NONNEG}),
        }, required=("name", "s", "max_thrust"))),
    }),
    "static": Block({"load_steps": INT1, "max_iterations": INT1, "tolerance": POS, "tangent": _enum(TANGENTS)}),
    "transient": Block({
        "duration": POS, "dt": POS, "rho_inf": Leaf(type="number", minimum=0, maximum=1), "max_iterations": INT1,
        "tolerance": POS, "output_every": INT1, "initial": _enum(INITIALS), "perturbation": NUM,
    }),
    "modal": Block({
        "count": Leaf(anyOf=[{"type": "integer", "minimum": 1}, {"type": "null"}]),
        "kinds": Leaf(type="array", items={"type": "string", "enum": list(STRAIN_NAMES)}),
        "symmetry": _enum(SYMMETRIES),
        "indices": Leaf(type="array", items={"type": "integer", "minimum": 1}),
        "about": _enum(ABOUTS),
    }),
    "body": Block({"velocity": VEC3, "angular_velocity": VEC3, "position": VEC3, "orientation": VEC4}),
    "outputs": Block({"tip_member": STR}),
    "sensors": Block({
        "strain_gauges": Items(Block({
            "name": Leaf(type="string", pattern=GAUGE_NAME), "member": STR, "s": STATION, "y": NUM, "z": NUM,
            "direction": _enum(DIRECTIONS), "poisson": Leaf(type="number", minimum=0, maximum=0.5),
            "noise_sigma": NONNEG, "bias": NUM, "sample_rate": NONNEG, "filter_cutoff": NONNEG,
            "quantization": NONNEG, "delay": NONNEG, "seed": INT0,
        }, required=("name", "s"))),
    }),
    "aero": Block({
        "speed": POS, "density": POS, "altitude": Leaf(type="number", minimum=0, maximum=32000), "chord": POS,
        "reference_axis": Leaf(type="number", minimum=0, maximum=1),
        "members": Leaf(type="array", items={"type": "string"}),
        # lifting members of another chord or reference axis than the aircraft's (a tail beside the wing)
        "planform": Items(Block({"member": STR, "chord": POS, "reference_axis": Leaf(type="number", minimum=0, maximum=1)},
                                required=("member",))),
        "inflow_states": Leaf(type="integer", minimum=1, maximum=10),
        "control_surfaces": Items(Block({
            "name": STR, "member": STR, "s_start": STATION, "s_end": STATION,
            "hinge": Leaf(type="number", exclusiveMinimum=0, exclusiveMaximum=1),
            "deflection": NUM, "min_deflection": NUM, "max_deflection": NUM,
        }, required=("name", "hinge"))),
        # a named control driving several surfaces with gains (trailing edge down in B): ailerons, elevator
        "controls": Items(Block({
            "name": STR,
            "surfaces": Items(Block({"surface": STR, "gain": NUM}, required=("surface",))),
            "min_deflection": NUM, "max_deflection": NUM,
        }, required=("name", "surfaces"))),
        "gust": Block({"amplitude": NUM, "length": POS, "start": NUM}),
        "turbulence": Block({"sigma": NONNEG, "length_scale": POS, "seed": INT0, "sample_dt": POS}),
        "tip_loss": BOOL,
        "wind_input": BOOL,
        "drag": BOOL,
    }, required=("speed", "chord")),
}, required=("name", "structure"))

def json_schema() -> dict:
    """The JSON Schema (draft 2020-12) of a case file, from SCHEMA: what an editor checks as you type."""
    def node(sch) -> dict:
        if isinstance(sch, Leaf):
            return dict(sch.json)
        if isinstance(sch, Named):
            return {"type": "object", "minProperties": 1, "additionalProperties": node(sch.sub)}
        if isinstance(sch, Items):
            return {"type": "array", "items": node(sch.sub)}
        out = {"type": "object", "properties": {k: node(v) for k, v in sch.items()}, "additionalProperties": False}
        if sch.required:
            out["required"] = list(sch.required)
        return out

    doc = {"$schema": "https://json-schema.org/draft/2020-12/schema",
           "title": "strainbeam_ros case file",
           "description": "A case of the strain-based beam (docs/case_schema.md); generated from "
                          "strainbeam_ros/config.py SCHEMA by `strainbeam schema`. Cross-key rules (exactly one of "
                          "stiffness/stiffness_matrix or density/altitude, stations on the beam, names that must "
                          "exist) are checked by the loader only.",
           **node(SCHEMA)}
    doc["properties"]["structure"]["properties"]["members"]["minItems"] = 1  # "needs at least one member"
    return doc


def key_paths(sch=None, prefix: str = "") -> list[str]:
    """Every key path of the schema, `*` standing for a list index or a user-chosen name."""
    sch = SCHEMA if sch is None else sch
    if isinstance(sch, Leaf):
        return [prefix] if prefix else []
    if isinstance(sch, (Named, Items)):
        return key_paths(sch.sub, f"{prefix}.*" if prefix else "*")
    out = []
    for k, v in sch.items():
        p = f"{prefix}.{k}" if prefix else k
        out.append(p)
        if not isinstance(v, Leaf):
            out += key_paths(v, p)
    return out


DEFAULT_ELEMENTS = 10


# --------------------------------------------------------------------------------------
# YAML loading: safe loader with YAML 1.2 floats (PyYAML's 1.1 rules read `1e6` and
# `1.0e-3` as strings) and duplicate keys rejected.
# --------------------------------------------------------------------------------------

class _Loader(yaml.SafeLoader):
    pass


_Loader.yaml_implicit_resolvers = {k: list(v) for k, v in yaml.SafeLoader.yaml_implicit_resolvers.items()}
_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)(?:[eE][-+]?[0-9]+)?$"),
    list("-+0123456789."),
)


class _DuplicateKey(yaml.MarkedYAMLError):
    pass


def _construct_mapping(loader, node, deep=False):
    loader.flatten_mapping(node)
    seen = set()
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=deep)
        try:
            dup = key in seen
        except TypeError:
            dup = False
        if dup:
            raise _DuplicateKey(None, None, f"duplicate key {key!r}", key_node.start_mark)
        try:
            seen.add(key)
        except TypeError:
            pass
    return yaml.SafeLoader.construct_mapping(loader, node, deep=deep)


_Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


def _parse_yaml(text: str, file: str) -> Any:
    try:
        return yaml.load(text, Loader=_Loader)
    except yaml.MarkedYAMLError as e:
        mark = e.problem_mark or e.context_mark
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        what = e.problem or e.context or "syntax error"
        raise ConfigError(file, where, f"invalid YAML: {what}") from None
    except yaml.YAMLError as e:
        raise ConfigError(file, "", f"invalid YAML: {e}") from None


# --------------------------------------------------------------------------------------
# Locating case files
# --------------------------------------------------------------------------------------

def case_dirs() -> list[Path]:
    """Directories searched for a case given by bare name (e.g. ``cantilever_1m``)."""
    dirs = [Path.cwd() / "config" / "cases", Path(__file__).resolve().parent.parent / "config" / "cases"]
    prefixes = [sys.prefix] + [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    dirs += [Path(p) / "share" / "strainbeam_ros" / "config" / "cases" for p in prefixes]
    out: list[Path] = []
    for d in dirs:
        if d not in out:
            out.append(d)
    return out


def resolve_case_path(case: str | os.PathLike) -> Path:
    """A path as given if it exists; otherwise a bare name looked up in `case_dirs()`.

    Returns the given path unchanged when nothing is found (reading it then reports the error).
    """
    p = Path(case)
    if p.exists() or p.parent != Path(".") or p.is_absolute():
        return p
    names = [p.name] if p.suffix in (".yaml", ".yml") else [p.name + ".yaml", p.name + ".yml"]
    for d in case_dirs():
        for n in names:
            if (d / n).is_file():
                return d / n
    return p


# --------------------------------------------------------------------------------------
# Overrides
# --------------------------------------------------------------------------------------

def _split_key(dotted: str) -> list[str]:
    parts = dotted.split(".")
    if not dotted or any(not p for p in parts):
        raise ValueError(dotted)
    return parts


def apply_override(tree: dict, assignment: str, file: str) -> None:
    """Apply one ``dotted.key=value`` to the raw tree in place."""
    if "=" not in assignment:
        raise ConfigError(file, assignment.strip() or "--set",
                          f"--set expects dotted.key=value, got {assignment!r}")
    key, _, text = assignment.partition("=")
    key = key.strip()
    try:
        parts = _split_key(key)
    except ValueError:
        raise ConfigError(file, key or "--set", f"--set: malformed key in {assignment!r}") from None
    try:
        value = yaml.load(text, Loader=_Loader) if text.strip() else None
    except yaml.YAMLError:
        raise ConfigError(file, key, f"--set: cannot parse value {text!r}") from None

    schema: Any = SCHEMA
    node: Any = tree
    for i, part in enumerate(parts):
        here = ".".join(parts[: i + 1])
        last = i == len(parts) - 1
        if isinstance(schema, dict):
            if part not in schema:
                raise ConfigError(file, here, "unknown key (from --set)")
            if not isinstance(node, dict):
                raise ConfigError(file, ".".join(parts[:i]) or key, "is not a mapping; cannot --set inside it")
            if last:
                node[part] = value
                return
            sub = schema[part]
            if node.get(part) is None:
                if isinstance(sub, dict):
                    node[part] = {}
                elif isinstance(sub, Named):
                    node[part] = {}
                else:
                    raise ConfigError(file, here, "is not in the case file; cannot --set inside it")
            schema, node = sub, node[part]
        elif isinstance(schema, Named):
            if not isinstance(node, dict):
                raise ConfigError(file, ".".join(parts[:i]), "is not a mapping; cannot --set inside it")
            if part not in node:
                raise ConfigError(file, here, f"no entry named {part!r} (from --set)")
            if last:
                node[part] = value
                return
            schema, node = schema.sub, node[part]
        elif isinstance(schema, (Items, Leaf)):
            leaf = isinstance(schema, Leaf)
            if not isinstance(node, list):
                what = "unknown key (from --set)" if leaf else "is not a list"
                raise ConfigError(file, here if leaf else ".".join(parts[:i]), what)
            if not re.fullmatch(r"\d+", part):
                raise ConfigError(file, here, "list entries are addressed by a 0-based index (from --set)")
            idx = int(part)
            if idx >= len(node):
                raise ConfigError(file, here, f"index {idx} out of range: the list has {len(node)} entries")
            if last:
                node[idx] = value
                return
            if leaf:
                raise ConfigError(file, ".".join(parts[: i + 2]), "unknown key (from --set)")
            schema, node = schema.sub, node[idx]
        else:  # pragma: no cover - schema construction error
            raise AssertionError(schema)


# --------------------------------------------------------------------------------------
# Validation helpers: each takes the raw value and its dotted key.
# --------------------------------------------------------------------------------------

def _axis_quat(axis, angle: float) -> np.ndarray:
    """Unit quaternion (x, y, z, w) of a rotation by `angle` about `axis`."""
    a = np.asarray(axis, float)
    a = a / np.linalg.norm(a)
    return np.concatenate([np.sin(0.5 * angle) * a, [np.cos(0.5 * angle)]])


def _quat_xyzw_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a b of (x, y, z, w) quaternions: rotation b, then a (R(a b) = R(a) R(b))."""
    av, aw, bv, bw = a[:3], a[3], b[:3], b[3]
    return np.concatenate([aw * bv + bw * av + np.cross(av, bv), [aw * bw - av @ bv]])


class _V:
    """Validator bound to one file."""

    def __init__(self, file: str):
        self.file = file

    def err(self, key: str, msg: str) -> ConfigError:
        return ConfigError(self.file, key, msg)

    # structure ------------------------------------------------------------------------
    def mapping(self, value, key: str, schema: dict) -> dict:
        required = getattr(schema, "required", ())
        if value is None:
            value = {}
        if not isinstance(value, dict):
            raise self.err(key or "(top level)", f"expected a mapping, got {_typename(value)}")
        for k in value:
            if not isinstance(k, str) or k not in schema:
                raise self.err(_join(key, _key_text(k)), "unknown key")
        for r in required:
            if value.get(r) is None:
                raise self.err(_join(key, r), "is required")
        return value

    def list_of(self, value, key: str) -> list:
        if value is None:
            return []
        if not isinstance(value, list):
            raise self.err(key, f"expected a list, got {_typename(value)}")
        return value

    # scalars --------------------------------------------------------------------------
    def number(self, value, key: str, default=None, *, positive=False, nonneg=False,
               lo=None, hi=None) -> float:
        if value is None:
            if default is None:
                raise self.err(key, "is required")
            value = default
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.err(key, f"expected a number, got {_typename(value)} {value!r}")
        x = float(value)
        if not math.isfinite(x):
            raise self.err(key, f"must be finite, got {x}")
        if positive and not x > 0:
            raise self.err(key, f"must be positive, got {_fmt(x)}")
        if nonneg and x < 0:
            raise self.err(key, f"must be >= 0, got {_fmt(x)}")
        if lo is not None and x < lo:
            raise self.err(key, f"must be >= {_fmt(lo)}, got {_fmt(x)}")
        if hi is not None and x > hi:
            raise self.err(key, f"must be <= {_fmt(hi)}, got {_fmt(x)}")
        return x

    def integer(self, value, key: str, default=None, *, minimum=None) -> int:
        if value is None:
            if default is None:
                raise self.err(key, "is required")
            value = default
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.err(key, f"expected an integer, got {_typename(value)} {value!r}")
        if minimum is not None and value < minimum:
            raise self.err(key, f"must be an integer >= {minimum}, got {value}")
        return int(value)

    def boolean(self, value, key: str, default: bool) -> bool:
        if value is None:
            return default
        if not isinstance(value, bool):
            raise self.err(key, f"expected true or false, got {_typename(value)} {value!r}")
        return value

    def string(self, value, key: str, default=None) -> str:
        if value is None:
            if default is None:
                raise self.err(key, "is required")
            return default
        if not isinstance(value, str):
            raise self.err(key, f"expected a string, got {_typename(value)} {value!r}")
        return value

    def choice(self, value, key: str, choices: tuple[str, ...], default: str) -> str:
        s = self.string(value, key, default)
        if s not in choices:
            raise self.err(key, f"must be one of {', '.join(choices)}; got {s!r}")
        return s

    def vector(self, value, key: str, n: int, default=None) -> tuple[float, ...]:
        if value is None:
            if default is None:
                raise self.err(key, "is required")
            return tuple(float(v) for v in default)
        if not isinstance(value, list) or len(value) != n:
            raise self.err(key, f"expected a list of {n} numbers, got {_short(value)}")
        return tuple(self.number(v, f"{key}.{i}") for i, v in enumerate(value))

    # the case -------------------------------------------------------------------------
    def section(self, raw, key: str) -> Section:
        raw = self.mapping(raw, key, SCHEMA["structure"]["sections"].sub)
        has_d = raw.get("stiffness") is not None
        has_m = raw.get("stiffness_matrix") is not None
        if has_d == has_m:
            raise self.err(_join(key, "stiffness"), "give exactly one of stiffness or stiffness_matrix")
        if has_d:
            sk = _join(key, "stiffness")
            d = self.mapping(raw["stiffness"], sk, _STRAINS)
            K = np.diag([self.number(d[n], f"{sk}.{n}", positive=True) for n in STRAIN_NAMES])
        else:
            sk = _join(key, "stiffness_matrix")
            rows = raw["stiffness_matrix"]
            if not isinstance(rows, list) or len(rows) != 4:
                raise self.err(sk, f"expected a 4x4 list of numbers, got {_short(rows)}")
            K = np.array([self.vector(r, f"{sk}.{i}", 4) for i, r in enumerate(rows)])
            for i in range(4):
                if not K[i, i] > 0:
                    raise self.err(f"{sk}.{i}.{i}",
                                   f"{STRAIN_NAMES[i]} stiffness must be positive, got {_fmt(K[i, i])}")
            if not np.allclose(K, K.T, rtol=1e-9, atol=1e-12 * np.abs(K).max()):
                i, j = np.unravel_index(np.argmax(np.abs(K - K.T)), K.shape)
                raise self.err(sk, f"must be symmetric: entry [{i}][{j}] = {_fmt(K[i, j])} "
                                   f"but [{j}][{i}] = {_fmt(K[j, i])}")
            K = 0.5 * (K + K.T)
        ev = np.linalg.eigvalsh(K)
        if not ev.min() > 1e-12 * ev.max():
            raise self.err(sk, f"must be positive definite (smallest eigenvalue {_fmt(ev.min())})")
        mass = self.number(raw["mass"], _join(key, "mass"), positive=True)
        cg = self.vector(raw.get("cg"), _join(key, "cg"), 2, default=(0.0, 0.0))
        ik = _join(key, "inertia")
        ir = self.mapping(raw.get("inertia"), ik, _INERTIA)
        inertia = tuple(self.number(ir.get(n), f"{ik}.{n}", 0.0, nonneg=True) for n in _INERTIA)
        return Section(stiffness=K, mass=mass, cg=cg, inertia=inertia)

    def member(self, raw, key: str, sections: dict, elements_all: int | None) -> tuple[Member, object]:
        """The member (hung from B) and, for a member hung from another, the raw root.member and root.s,
        resolved by `hang` once every member is known."""
        raw = self.mapping(raw, key, SCHEMA["structure"]["members"].sub)
        name = self.string(raw["name"], _join(key, "name"))
        length = self.number(raw["length"], _join(key, "length"), positive=True)
        sec = self.string(raw["section"], _join(key, "section"))
        if sec not in sections:
            known = ", ".join(sections) or "none defined"
            raise self.err(_join(key, "section"), f"no section named {sec!r} in structure.sections ({known})")
        ek = _join(key, "elements")
        elements = self.integer(raw.get("elements"), ek, DEFAULT_ELEMENTS, minimum=1)
        if elements_all is not None:
            elements = elements_all
        rk = _join(key, "root")
        root = self.mapping(raw.get("root"), rk, SCHEMA["structure"]["members"].sub["root"])
        # every value's own type and range first, then the rules between keys
        parent = None if root.get("member") is None else self.string(root["member"], f"{rk}.member")
        s_raw = root.get("s")
        if isinstance(s_raw, str):
            if s_raw != "tip":
                raise self.err(f"{rk}.s", f"expected a number or \"tip\", got {s_raw!r}")
        elif s_raw is not None:
            self.number(s_raw, f"{rk}.s", nonneg=True)
        orientation = self.orientation(root.get("orientation"), f"{rk}.orientation")
        hung = parent is not None
        if hung:
            for k in ("sweep", "dihedral", "pitch"):
                if root.get(k) is not None:
                    raise self.err(f"{rk}.{k}", "applies to a member hung from the body only; give "
                                                f"{rk}.orientation for one hung from root.member")
        else:
            for k in ("s", "orientation"):
                if root.get(k) is not None:
                    raise self.err(f"{rk}.{k}", f"needs {rk}.member (the member this one is hung from)")
        member = Member(
            name=name, length=length, elements=elements, section=sections[sec],
            root_position=self.vector(root.get("position"), f"{rk}.position", 3, (0.0, 0.0, 0.0)),
            sweep=self.number(root.get("sweep"), f"{rk}.sweep", 0.0),
            dihedral=self.number(root.get("dihedral"), f"{rk}.dihedral", 0.0),
            pitch=self.number(root.get("pitch"), f"{rk}.pitch", 0.0),
            initial_strain=self.vector(raw.get("initial_strain"), _join(key, "initial_strain"), 4,
                                       (0.0, 0.0, 0.0, 0.0)),
            orientation=orientation,
        )
        return member, ((parent, s_raw) if hung else None)

    def orientation(self, raw, key: str) -> tuple[float, float, float, float]:
        """A joint's rotation from the parent's local frame, as a unit quaternion (x, y, z, w): given as
        quaternion [x, y, z, w], euler [yaw, pitch, roll] (rad, intrinsic z-y'-x'', R = Rz Ry' Rx'', the
        sequence of sweep/dihedral/pitch: yaw = -sweep, pitch = -dihedral, roll = pitch) or axis_angle
        {axis, angle (rad)}; none: no rotation."""
        sch = SCHEMA["structure"]["members"].sub["root"]["orientation"]
        raw = self.mapping(raw, key, sch)
        forms = {}
        if raw.get("quaternion") is not None:
            forms["quaternion"] = np.array(self.vector(raw["quaternion"], f"{key}.quaternion", 4))
        if raw.get("euler") is not None:
            forms["euler"] = self.vector(raw["euler"], f"{key}.euler", 3)
        if raw.get("axis_angle") is not None:
            ak = f"{key}.axis_angle"
            aa = self.mapping(raw["axis_angle"], ak, sch["axis_angle"])
            angle = None if aa.get("angle") is None else self.number(aa["angle"], f"{ak}.angle")
            axis = np.array(self.vector(aa.get("axis"), f"{ak}.axis", 3))
            if angle is None:
                raise self.err(f"{ak}.angle", "is required")
            if not np.linalg.norm(axis) > 0:
                raise self.err(f"{ak}.axis", "must not be zero")
            forms["axis_angle"] = (axis, angle)
        if len(forms) > 1:
            raise self.err(key, f"give exactly one of quaternion, euler or axis_angle (got {' and '.join(forms)})")
        if "quaternion" in forms:
            q = forms["quaternion"]
            n = float(np.linalg.norm(q))
            if abs(n - 1.0) > 1e-6:
                raise self.err(f"{key}.quaternion", f"must be a unit quaternion [x, y, z, w] (its norm is {n:.9g})")
            return tuple(float(c) for c in q / n)
        if "euler" in forms:
            yaw, pitch, roll = forms["euler"]
            q = _quat_xyzw_mul(_quat_xyzw_mul(_axis_quat((0, 0, 1), yaw), _axis_quat((0, 1, 0), pitch)),
                               _axis_quat((1, 0, 0), roll))
            return tuple(float(c) for c in q)
        if "axis_angle" in forms:
            return tuple(float(c) for c in _axis_quat(*forms["axis_angle"]))
        return (0.0, 0.0, 0.0, 1.0)

    def hang(self, members: list[Member], hangs: list) -> list[Member]:
        """Resolve root.member / root.s of the members hung from others: the parent must exist, come
        earlier in the list (no cycle) and the joint must be one of its element ends (a node of its mesh)."""
        names = [m.name for m in members]
        parent = {}
        for i, h in enumerate(hangs):
            if h is None:
                continue
            pk = f"structure.members.{i}.root.member"
            if h[0] not in names:
                raise self.err(pk, f"no member named {h[0]!r} (members: {', '.join(names)})")
            parent[i] = names.index(h[0])
        for i in parent:
            path, j = [i], parent[i]
            while j in parent and j not in path:
                path.append(j)
                j = parent[j]
            if j in path:
                loop = " -> ".join(names[k] for k in path[path.index(j):] + [j])
                raise self.err(f"structure.members.{i}.root.member", f"the members hang from each other in a cycle "
                                                                      f"({loop}); one must hang from the body")
        out = list(members)
        for i, pi in parent.items():
            rk = f"structure.members.{i}.root"
            if pi > i:
                raise self.err(f"{rk}.member", f"member {names[pi]!r} must be listed before {names[i]!r}, "
                                               "which hangs from it")
            P = members[pi]
            s = self.station(hangs[i][1], f"{rk}.s", P, default=None if hangs[i][1] is not None else P.length)
            ds = P.length / P.elements
            k = int(round(s / ds))
            if abs(k * ds - s) > 1e-9 * P.length:
                raise self.err(f"{rk}.s", f"s = {_fmt(s)} is not an element end of member {P.name!r} (its "
                                          f"{P.elements} elements end every {_fmt(ds)} m): the joint is a node of "
                                          "the parent's mesh; move it or change the parent's elements")
            out[i] = dataclasses.replace(members[i], parent=pi, parent_s=k * ds)
        return out

    def time(self, raw, key: str) -> TimeFunction:
        raw = self.mapping(raw, key, _TIME)
        return TimeFunction(
            kind=self.choice(raw.get("kind"), f"{key}.kind", TIME_KINDS, "constant"),
            frequency=self.number(raw.get("frequency"), f"{key}.frequency", 0.0),
            phase=self.number(raw.get("phase"), f"{key}.phase", 0.0),
            start=self.number(raw.get("start"), f"{key}.start", 0.0),
            duration=self.number(raw.get("duration"), f"{key}.duration", 0.0, nonneg=True),
        )

    def member_ref(self, value, key: str, members: list[Member]) -> int:
        names = [m.name for m in members]
        if value is None:
            if len(members) == 1:
                return 0
            raise self.err(key, f"is required when there are several members ({', '.join(names)})")
        name = self.string(value, key)
        if name not in names:
            raise self.err(key, f"no member named {name!r} (members: {', '.join(names)})")
        return names.index(name)

    def station(self, value, key: str, member: Member, default=None) -> float:
        if isinstance(value, str):
            if value != "tip":
                raise self.err(key, f"expected a number or \"tip\", got {value!r}")
            return float(member.length)
        s = self.number(value, key, default)
        if s < 0 or s > member.length * (1 + 1e-12):
            raise self.err(key, f"s = {_fmt(s)} is off the beam (member {member.name!r} spans "
                                f"0 to {_fmt(member.length)} m)")
        return min(s, float(member.length))

    def case(self, tree) -> Case:
        if tree is None:
            raise ConfigError(self.file, "", "the case file is empty")
        top = self.mapping(tree, "", SCHEMA)
        name = self.string(top["name"], "name")
        if not name.strip():
            raise self.err("name", "must not be empty")
        description = self.string(top.get("description"), "description", "")

        # structure
        st = self.mapping(top["structure"], "structure", SCHEMA["structure"])
        boundary = self.choice(st.get("boundary"), "structure.boundary", BOUNDARIES, "clamped")
        elements_all = None
        if st.get("elements") is not None:
            elements_all = self.integer(st["elements"], "structure.elements", minimum=1)
        damping = self.number(st.get("damping"), "structure.damping", 0.0, nonneg=True)
        gravity = self.vector(st.get("gravity"), "structure.gravity", 3, (0.0, 0.0, 0.0))
        raw_sections = st["sections"]
        if not isinstance(raw_sections, dict) or not raw_sections:
            raise self.err("structure.sections", f"expected a mapping of named sections, got {_short(raw_sections)}")
        sections = {}
        for sname, sraw in raw_sections.items():
            if not isinstance(sname, str):
                raise self.err(f"structure.sections.{sname}", "section names must be strings")
            sections[sname] = self.section(sraw, f"structure.sections.{sname}")
        raw_members = self.list_of(st["members"], "structure.members")
        if not raw_members:
            raise self.err("structure.members", "needs at least one member")
        members: list[Member] = []
        hangs = []
        for i, mraw in enumerate(raw_members):
            m, h = self.member(mraw, f"structure.members.{i}", sections, elements_all)
            if any(o.name == m.name for o in members):
                raise self.err(f"structure.members.{i}.name", f"duplicate member name {m.name!r}")
            members.append(m)
            hangs.append(h)
        members = self.hang(members, hangs)
        masses = self.point_masses(st.get("point_masses"), members)
        structure = Structure(members=tuple(members), boundary=boundary, damping=damping, gravity=gravity,
                              point_masses=masses)

        # loads
        loads = self.mapping(top.get("loads"), "loads", SCHEMA["loads"])
        points = []
        for i, raw in enumerate(self.list_of(loads.get("points"), "loads.points")):
            k = f"loads.points.{i}"
            raw = self.mapping(raw, k, SCHEMA["loads"]["points"].sub)
            mi = self.member_ref(raw.get("member"), f"{k}.member", members)
            points.append(PointLoad(
                name=self.string(raw.get("name"), f"{k}.name", f"point{i}"),
                member=mi,
                s=self.station(raw.get("s"), f"{k}.s", members[mi]),
                force=self.vector(raw.get("force"), f"{k}.force", 3, (0.0, 0.0, 0.0)),
                moment=self.vector(raw.get("moment"), f"{k}.moment", 3, (0.0, 0.0, 0.0)),
                follower=self.boolean(raw.get("follower"), f"{k}.follower", False),
                time=self.time(raw.get("time"), f"{k}.time"),
            ))
        dists = []
        for i, raw in enumerate(self.list_of(loads.get("distributed"), "loads.distributed")):
            k = f"loads.distributed.{i}"
            raw = self.mapping(raw, k, SCHEMA["loads"]["distributed"].sub)
            mi = self.member_ref(raw.get("member"), f"{k}.member", members)
            mem = members[mi]
            s0 = self.station(raw.get("s_start"), f"{k}.s_start", mem, 0.0)
            s1 = self.station(raw.get("s_end"), f"{k}.s_end", mem, mem.length)
            if s1 < s0:
                raise self.err(f"{k}.s_end", f"must be >= s_start ({_fmt(s0)}), got {_fmt(s1)}")
            dists.append(DistributedLoad(
                name=self.string(raw.get("name"), f"{k}.name", f"distributed{i}"),
                member=mi, s_start=s0, s_end=s1,
                force=self.vector(raw.get("force"), f"{k}.force", 3, (0.0, 0.0, 0.0)),
                moment=self.vector(raw.get("moment"), f"{k}.moment", 3, (0.0, 0.0, 0.0)),
                follower=self.boolean(raw.get("follower"), f"{k}.follower", False),
                time=self.time(raw.get("time"), f"{k}.time"),
            ))

        engines = self.thrust(loads.get("thrust"), members, points)

        # solution settings
        d = StaticSettings()
        sr = self.mapping(top.get("static"), "static", SCHEMA["static"])
        static = StaticSettings(
            load_steps=self.integer(sr.get("load_steps"), "static.load_steps", d.load_steps, minimum=1),
            max_iterations=self.integer(sr.get("max_iterations"), "static.max_iterations", d.max_iterations,
                                        minimum=1),
            tolerance=self.number(sr.get("tolerance"), "static.tolerance", d.tolerance, positive=True),
            tangent=self.choice(sr.get("tangent"), "static.tangent", TANGENTS, d.tangent),
        )
        d = TransientSettings()
        tr = self.mapping(top.get("transient"), "transient", SCHEMA["transient"])
        duration = self.number(tr.get("duration"), "transient.duration", d.duration, positive=True)
        dt = self.number(tr.get("dt"), "transient.dt", d.dt, positive=True)
        if dt > duration:
            raise self.err("transient.dt", f"must not exceed transient.duration ({_fmt(duration)} s), got {_fmt(dt)}")
        transient = TransientSettings(
            duration=duration, dt=dt,
            rho_inf=self.number(tr.get("rho_inf"), "transient.rho_inf", d.rho_inf, lo=0.0, hi=1.0),
            max_iterations=self.integer(tr.get("max_iterations"), "transient.max_iterations", d.max_iterations,
                                        minimum=1),
            tolerance=self.number(tr.get("tolerance"), "transient.tolerance", d.tolerance, positive=True),
            output_every=self.integer(tr.get("output_every"), "transient.output_every", d.output_every, minimum=1),
            initial=self.choice(tr.get("initial"), "transient.initial", INITIALS, d.initial),
            perturbation=self.number(tr.get("perturbation"), "transient.perturbation", d.perturbation),
        )
        mr = self.mapping(top.get("modal"), "modal", SCHEMA["modal"])
        count = None
        if mr.get("count") is not None:
            count = self.integer(mr["count"], "modal.count", minimum=1)
        kinds = []
        for i, v in enumerate(self.list_of(mr.get("kinds"), "modal.kinds")):
            kinds.append(self.choice(v, f"modal.kinds.{i}", STRAIN_NAMES, ""))
        indices = [self.integer(v, f"modal.indices.{i}", minimum=1)
                   for i, v in enumerate(self.list_of(mr.get("indices"), "modal.indices"))]
        if indices != sorted(set(indices)):
            raise self.err("modal.indices", f"must be distinct and ascending, got {indices}")
        modal = ModalSettings(
            count=count, kinds=tuple(kinds),
            symmetry=self.choice(mr.get("symmetry"), "modal.symmetry", SYMMETRIES, "any"),
            indices=tuple(indices),
            about=self.choice(mr.get("about"), "modal.about", ABOUTS, "undeformed"),
        )
        br = self.mapping(top.get("body"), "body", SCHEMA["body"])
        q = self.vector(br.get("orientation"), "body.orientation", 4, (1.0, 0.0, 0.0, 0.0))
        qn = math.sqrt(sum(c * c for c in q))
        if qn == 0.0:
            raise self.err("body.orientation", "quaternion must not be zero")
        body = BodyInitial(
            velocity=self.vector(br.get("velocity"), "body.velocity", 3, (0.0, 0.0, 0.0)),
            angular_velocity=self.vector(br.get("angular_velocity"), "body.angular_velocity", 3, (0.0, 0.0, 0.0)),
            position=self.vector(br.get("position"), "body.position", 3, (0.0, 0.0, 0.0)),
            orientation=tuple(c / qn for c in q),
        )
        orr = self.mapping(top.get("outputs"), "outputs", SCHEMA["outputs"])
        tip = 0
        if orr.get("tip_member") is not None:
            tip = self.member_ref(orr["tip_member"], "outputs.tip_member", members)

        aero = None
        if top.get("aero") is not None:
            aero = self.aero(top["aero"], members)
            if boundary == "free" and br.get("velocity") is None:
                # in free flight the air is at rest in G: the body flies into it at aero.speed along B_y
                body = replace(body, velocity=(0.0, aero.speed, 0.0))

        gauges = self.gauges(top.get("sensors"), members)

        case = Case(
            name=name, structure=structure, point_loads=tuple(points), distributed_loads=tuple(dists),
            static=static, transient=transient, modal=modal, body=body, tip_member=tip,
            description=description, aero=aero, gauges=gauges, thrust=engines,
        )
        _check_resources(case, self.file)
        return case

    def thrust(self, raw, members: list[Member], points: list) -> tuple:
        """loads.thrust: each engine becomes a follower point load appended to `points` (after loads.points,
        whose indices stay as written) and a model.Thrust naming it."""
        out, names = [], {pl.name for pl in points}
        for i, r in enumerate(self.list_of(raw, "loads.thrust")):
            k = f"loads.thrust.{i}"
            r = self.mapping(r, k, SCHEMA["loads"]["thrust"].sub)
            name = self.topic_name(r["name"], f"{k}.name", names, "name", " (engines and loads.points name stations)")
            mi = self.member_ref(r.get("member"), f"{k}.member", members)
            s = self.station(r.get("s"), f"{k}.s", members[mi])
            d = np.array(self.vector(r.get("direction"), f"{k}.direction", 3, (0.0, 1.0, 0.0)))
            if abs(np.linalg.norm(d) - 1.0) > 1e-3:
                raise self.err(f"{k}.direction", f"must be a unit vector in the local frame w, got |direction| = "
                                                 f"{_fmt(float(np.linalg.norm(d)))}")
            d = d / np.linalg.norm(d)
            lo = self.number(r.get("min_thrust"), f"{k}.min_thrust", 0.0)
            hi = self.number(r["max_thrust"], f"{k}.max_thrust")
            if hi <= lo:
                raise self.err(f"{k}.max_thrust", f"must exceed min_thrust ({_fmt(lo)} N), got {_fmt(hi)}")
            thrust = self.number(r.get("thrust"), f"{k}.thrust", lo, lo=lo, hi=hi)
            rate = math.inf
            if r.get("max_rate") is not None:
                rate = self.number(r["max_rate"], f"{k}.max_rate", positive=True)
            tk = f"{k}.time"
            tr = self.mapping(r.get("time"), tk, SCHEMA["loads"]["thrust"].sub["time"])
            kind = self.choice(tr.get("kind"), f"{tk}.kind", THRUST_TIME_KINDS, "constant")
            if kind != "constant" and lo > 0.0:
                raise self.err(f"{tk}.kind", f"a {kind} schedule starts from 0 N, below min_thrust = {_fmt(lo)} N")
            time = TimeFunction(kind=kind, start=self.number(tr.get("start"), f"{tk}.start", 0.0),
                                duration=self.number(tr.get("duration"), f"{tk}.duration", 0.0, nonneg=True))
            points.append(PointLoad(name=name, member=mi, s=s, force=tuple(float(x) for x in thrust * d),
                                    follower=True, time=time))
            out.append(Thrust(name=name, point_load=len(points) - 1, direction=tuple(float(x) for x in d),
                              thrust=thrust, min_thrust=lo, max_thrust=hi, max_rate=rate))
        return tuple(out)

    def point_masses(self, raw, members: list[Member]) -> tuple:
        out, names = [], set()
        for i, r in enumerate(self.list_of(raw, "structure.point_masses")):
            k = f"structure.point_masses.{i}"
            r = self.mapping(r, k, SCHEMA["structure"]["point_masses"].sub)
            name = self.string(r["name"], f"{k}.name")
            if name in names:
                raise self.err(f"{k}.name", f"duplicate point mass name {name!r}")
            names.add(name)
            mi = self.member_ref(r.get("member"), f"{k}.member", members)
            out.append(PointMass(
                name=name, member=mi, s=self.station(r.get("s"), f"{k}.s", members[mi]),
                mass=self.number(r["mass"], f"{k}.mass", nonneg=True),
                offset=self.vector(r.get("offset"), f"{k}.offset", 3, (0.0, 0.0, 0.0)),
                inertia=self.inertia_tensor(r.get("inertia"), f"{k}.inertia"),
            ))
        return tuple(out)

    def inertia_tensor(self, value, key: str) -> tuple:
        """A rigid body's inertia about its centre: 3 principal values (about w_x, w_y, w_z) or a symmetric
        3x3 tensor, positive semi-definite and with each principal value at most the sum of the other two
        (the second moments tr(I)/2 - I of a real mass distribution are then >= 0)."""
        if value is None:
            return ((0.0, 0.0, 0.0),) * 3
        if isinstance(value, list) and len(value) == 3 and all(isinstance(v, list) for v in value):
            I = np.array([self.vector(v, f"{key}.{i}", 3) for i, v in enumerate(value)])
            if not np.allclose(I, I.T, rtol=1e-9, atol=1e-12 * max(np.abs(I).max(), 1e-300)):
                i, j = np.unravel_index(np.argmax(np.abs(I - I.T)), I.shape)
                raise self.err(key, f"must be symmetric: entry [{i}][{j}] = {_fmt(I[i, j])} "
                                    f"but [{j}][{i}] = {_fmt(I[j, i])}")
            I = 0.5 * (I + I.T)
        elif isinstance(value, list) and len(value) == 3:
            I = np.diag([self.number(v, f"{key}.{i}") for i, v in enumerate(value)])
        else:
            raise self.err(key, f"expected 3 principal values or a 3x3 list of numbers (kg m^2), got {_short(value)}")
        ev = np.linalg.eigvalsh(I)
        tol = 1e-12 * max(abs(ev).max(), 1e-300)
        if ev.min() < -tol:
            raise self.err(key, f"must be positive semi-definite (smallest principal value {_fmt(ev.min())} kg m^2)")
        if 2.0 * ev.max() > ev.sum() + tol:
            raise self.err(key, f"is not a rigid body's inertia: the principal value {_fmt(ev.max())} exceeds the "
                                f"sum of the other two ({_fmt(ev.sum() - ev.max())} kg m^2)")
        return tuple(tuple(float(x) for x in row) for row in I)

    def controls(self, raw, surfaces: list) -> tuple:
        """aero.controls: named links of control surfaces (their names share one namespace: a command's
        JointState names either)."""
        names = [cs.name for cs in surfaces]
        out = []
        for i, cr in enumerate(self.list_of(raw, "aero.controls")):
            k = f"aero.controls.{i}"
            cr = self.mapping(cr, k, SCHEMA["aero"]["controls"].sub)
            name = self.string(cr["name"], f"{k}.name")
            if name in names:
                raise self.err(f"{k}.name", f"{name!r} already names a control surface or control")
            names.append(name)
            links = self.list_of(cr["surfaces"], f"{k}.surfaces")
            if not links:
                raise self.err(f"{k}.surfaces", "must list at least one control surface")
            driven = []
            for j, lr in enumerate(links):
                kj = f"{k}.surfaces.{j}"
                lr = self.mapping(lr, kj, SCHEMA["aero"]["controls"].sub["surfaces"].sub)
                sname = self.string(lr["surface"], f"{kj}.surface")
                idx = next((n for n, cs in enumerate(surfaces) if cs.name == sname), None)
                if idx is None:
                    raise self.err(f"{kj}.surface", f"no control surface named {sname!r} (aero.control_surfaces: "
                                                    f"{', '.join(cs.name for cs in surfaces) or 'none'})")
                if any(d == idx for d, _ in driven):
                    raise self.err(f"{kj}.surface", f"control surface {sname!r} is already linked to {name!r}")
                gain = self.number(lr.get("gain"), f"{kj}.gain", 1.0)
                if gain == 0.0:
                    raise self.err(f"{kj}.gain", "must not be 0 (leave the surface out)")
                driven.append((idx, gain))
            lo = self.number(cr.get("min_deflection"), f"{k}.min_deflection", -0.5)
            hi = self.number(cr.get("max_deflection"), f"{k}.max_deflection", 0.5)
            if hi <= lo:
                raise self.err(f"{k}.max_deflection", f"must exceed min_deflection ({_fmt(lo)}), got {_fmt(hi)}")
            out.append(Control(name, tuple(driven), lo, hi))
        return tuple(out)

    def topic_name(self, raw, key: str, names: set, what: str, why: str = "") -> str:
        """A name that becomes a topic's last token (strain_gauges/<name>, loads/wrench/<name>): a ROS name
        token, unique among `names` (added to them)."""
        name = self.string(raw, key)
        if not re.fullmatch(GAUGE_NAME.strip("^$"), name):
            raise self.err(key, f"must be a valid ROS name token (letters, digits, _), got {name!r}")
        if name in names:
            raise self.err(key, f"duplicate {what} {name!r}{why}")
        names.add(name)
        return name

    def gauges(self, raw, members: list[Member]) -> tuple:
        raw = self.mapping(raw, "sensors", SCHEMA["sensors"])
        out, names = [], set()
        for i, g in enumerate(self.list_of(raw.get("strain_gauges"), "sensors.strain_gauges")):
            k = f"sensors.strain_gauges.{i}"
            g = self.mapping(g, k, SCHEMA["sensors"]["strain_gauges"].sub)
            name = self.topic_name(g["name"], f"{k}.name", names, "gauge name")
            mi = self.member_ref(g.get("member"), f"{k}.member", members)
            out.append(GaugeSpec(
                name=name, member=mi, s=self.station(g.get("s"), f"{k}.s", members[mi]),
                y=self.number(g.get("y"), f"{k}.y", 0.0), z=self.number(g.get("z"), f"{k}.z", 0.0),
                direction=self.choice(g.get("direction"), f"{k}.direction", DIRECTIONS, "axial"),
                poisson=self.number(g.get("poisson"), f"{k}.poisson", 0.3, lo=0.0, hi=0.5),
                noise_sigma=self.number(g.get("noise_sigma"), f"{k}.noise_sigma", 0.0, nonneg=True),
                bias=self.number(g.get("bias"), f"{k}.bias", 0.0),
                sample_rate=self.number(g.get("sample_rate"), f"{k}.sample_rate", 0.0, nonneg=True),
                filter_cutoff=self.number(g.get("filter_cutoff"), f"{k}.filter_cutoff", 0.0, nonneg=True),
                quantization=self.number(g.get("quantization"), f"{k}.quantization", 0.0, nonneg=True),
                delay=self.number(g.get("delay"), f"{k}.delay", 0.0, nonneg=True),
                seed=self.integer(g.get("seed"), f"{k}.seed", 0, minimum=0),
            ))
        return tuple(out)

    def aero(self, raw, members: list[Member]) -> Aero:
        raw = self.mapping(raw, "aero", SCHEMA["aero"])
        speed = self.number(raw["speed"], "aero.speed")
        if not speed > 0:
            raise self.err("aero.speed", f"must be positive when aerodynamics is on, got {_fmt(speed)}")
        has_rho, has_alt = raw.get("density") is not None, raw.get("altitude") is not None
        if has_rho == has_alt:
            raise self.err("aero.density", "give exactly one of aero.density or aero.altitude")
        if has_rho:
            rho = self.number(raw["density"], "aero.density")
            if not rho > 0:
                raise self.err("aero.density", f"must be positive, got {_fmt(rho)}")
        else:
            alt = self.number(raw["altitude"], "aero.altitude", lo=0.0, hi=32000.0)
            rho = float(isa_density(alt))
        chord = self.number(raw["chord"], "aero.chord", positive=True)
        ref = self.number(raw.get("reference_axis"), "aero.reference_axis", 0.5, lo=0.0, hi=1.0)
        names = [m.name for m in members]
        lifting = []
        for i, v in enumerate(self.list_of(raw.get("members"), "aero.members") or names):
            lifting.append(self.member_ref(v, f"aero.members.{i}", members))
        planform = []
        for i, pr in enumerate(self.list_of(raw.get("planform"), "aero.planform")):
            k = f"aero.planform.{i}"
            pr = self.mapping(pr, k, SCHEMA["aero"]["planform"].sub)
            mi = self.member_ref(pr.get("member"), f"{k}.member", members)
            if mi not in lifting:
                raise self.err(f"{k}.member", f"member {members[mi].name!r} is not a lifting member (aero.members)")
            if any(m == mi for m, _, _ in planform):
                raise self.err(f"{k}.member", f"member {members[mi].name!r} is already in aero.planform")
            planform.append((mi, self.number(pr.get("chord"), f"{k}.chord", chord, positive=True),
                             self.number(pr.get("reference_axis"), f"{k}.reference_axis", ref, lo=0.0, hi=1.0)))
        N = self.integer(raw.get("inflow_states"), "aero.inflow_states", 6, minimum=1)
        if N > 10:
            raise self.err("aero.inflow_states", f"must be <= 10 (the Peters matrices are ill-conditioned above), got {N}")
        surfaces = []
        for i, cr in enumerate(self.list_of(raw.get("control_surfaces"), "aero.control_surfaces")):
            k = f"aero.control_surfaces.{i}"
            cr = self.mapping(cr, k, SCHEMA["aero"]["control_surfaces"].sub)
            mi = self.member_ref(cr.get("member"), f"{k}.member", members)
            if mi not in lifting:
                raise self.err(f"{k}.member", f"member {members[mi].name!r} is not a lifting member (aero.members)")
            mem = members[mi]
            s0 = self.station(cr.get("s_start"), f"{k}.s_start", mem, 0.0)
            s1 = self.station(cr.get("s_end"), f"{k}.s_end", mem, mem.length)
            if s1 <= s0:
                raise self.err(f"{k}.s_end", f"must be > s_start ({_fmt(s0)}), got {_fmt(s1)}")
            hinge = self.number(cr["hinge"], f"{k}.hinge")
            if not 0.0 < hinge < 1.0:
                raise self.err(f"{k}.hinge", f"the hinge must lie inside the chord (0 < hinge < 1), got {_fmt(hinge)}")
            lo = self.number(cr.get("min_deflection"), f"{k}.min_deflection", -0.5)
            hi = self.number(cr.get("max_deflection"), f"{k}.max_deflection", 0.5)
            if hi <= lo:
                raise self.err(f"{k}.max_deflection", f"must exceed min_deflection ({_fmt(lo)}), got {_fmt(hi)}")
            dfl = self.number(cr.get("deflection"), f"{k}.deflection", 0.0, lo=lo, hi=hi)
            name = self.string(cr["name"], f"{k}.name")
            if any(cs.name == name for cs in surfaces):
                raise self.err(f"{k}.name", f"duplicate control surface name {name!r}")
            surfaces.append(ControlSurface(name, mi, s0, s1, hinge, dfl, lo, hi))
        controls = self.controls(raw.get("controls"), surfaces)
        gr = self.mapping(raw.get("gust"), "aero.gust", SCHEMA["aero"]["gust"])
        gust = Gust(amplitude=self.number(gr.get("amplitude"), "aero.gust.amplitude", 0.0),
                    length=self.number(gr.get("length"), "aero.gust.length", 10.0, positive=True),
                    start=self.number(gr.get("start"), "aero.gust.start", 0.0))
        tr = self.mapping(raw.get("turbulence"), "aero.turbulence", SCHEMA["aero"]["turbulence"])
        turb = Turbulence(sigma=self.number(tr.get("sigma"), "aero.turbulence.sigma", 0.0, nonneg=True),
                          length_scale=self.number(tr.get("length_scale"), "aero.turbulence.length_scale", 533.4,
                                                   positive=True),
                          seed=self.integer(tr.get("seed"), "aero.turbulence.seed", 0, minimum=0),
                          sample_dt=self.number(tr.get("sample_dt"), "aero.turbulence.sample_dt", 0.005,
                                                positive=True))
        return Aero(speed=speed, density=rho, chord=chord, reference_axis=ref, members=tuple(lifting),
                    inflow_states=N, control_surfaces=tuple(surfaces), controls=controls, gust=gust, turbulence=turb,
                    tip_loss=self.boolean(raw.get("tip_loss"), "aero.tip_loss", False),
                    wind_input=self.boolean(raw.get("wind_input"), "aero.wind_input", False),
                    planform=tuple(planform), drag=self.boolean(raw.get("drag"), "aero.drag", True))


def _join(key: str, sub) -> str:
    return f"{key}.{sub}" if key else str(sub)


def _typename(v) -> str:
    if v is None:
        return "nothing"
    return {bool: "a boolean", int: "an integer", float: "a number", str: "a string", list: "a list",
            dict: "a mapping"}.get(type(v), type(v).__name__)


def _key_text(k) -> str:
    """A key as an error names it: a printable name of at most 40 characters (a typo is recognizable,
    a line of some other file is not echoed whole)."""
    t = k if isinstance(k, str) and k.isprintable() else repr(k)
    return t if len(t) <= 40 else t[:37] + "..."


def _short(v) -> str:
    s = repr(v)
    return s if len(s) <= 60 else s[:57] + "..."


def _fmt(x: float) -> str:
    return f"{x:g}"


# --------------------------------------------------------------------------------------
# Public entry points
# --------------------------------------------------------------------------------------

_FILE_KINDS = ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO"), (stat.S_ISCHR, "a character device"),
               (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"))


def _read_case_text(path: str | os.PathLike) -> str:
    """The text of a case file, refused (one line, nothing of its content) unless it is a regular UTF-8 file
    within the case_bytes limit: /dev/zero or a FIFO would otherwise be read until memory runs out, or block."""
    file = str(path)
    limit = resource_limit("case_bytes")
    try:
        # O_NONBLOCK: opening a FIFO does not wait for a writer; fstat then tells what was opened
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        hint = ""
        if Path(path).parent == Path(".") and not Path(path).is_absolute():
            hint = f" (nor {Path(path).stem}.yaml in {', '.join(str(d) for d in case_dirs() if d.is_dir())})"
        raise ConfigError(file, "", f"no such case file{hint}") from None
    except OSError as e:
        raise ConfigError(file, "", f"cannot read case file: {e.strerror or type(e).__name__}") from None
    try:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            kind = next((k for test, k in _FILE_KINDS if test(mode)), "not a regular file")
            raise ConfigError(file, "", f"is {kind}, not a case file (case files are regular files)")
        chunks, size = [], 0
        while size <= limit:
            try:
                b = os.read(fd, min(1 << 16, limit + 1 - size))
            except OSError as e:
                raise ConfigError(file, "", f"cannot read case file: {e.strerror or type(e).__name__}") from None
            if not b:
                break
            chunks.append(b)
            size += len(b)
    finally:
        os.close(fd)
    if size > limit:
        raise ConfigError(file, "", f"is larger than the case-file limit of {limit} bytes; not a case file "
                                    f"(a larger one needs {LIMIT_ENV['case_bytes']}=BYTES)")
    try:
        return b"".join(chunks).decode("utf-8")
    except UnicodeDecodeError:
        raise ConfigError(file, "", "is not a text (UTF-8) file, not a case file") from None


def load_tree(path: str | os.PathLike, overrides: Iterable[str] = ()) -> dict:
    """The raw YAML tree of a case file with the overrides applied (not validated)."""
    file = str(path)
    text = _read_case_text(path)
    tree = _parse_yaml(text, file)
    if tree is None:
        tree = {}
    if not isinstance(tree, dict):
        raise ConfigError(file, "", f"expected a mapping at the top level, got {_typename(tree)}")
    if tree and not any(isinstance(k, str) and k in SCHEMA for k in tree):
        # e.g. /etc/passwd parses as one mapping: say what it is not, and echo none of it
        raise ConfigError(file, "", f"not a case file: none of its {len(tree)} top-level key(s) is a case key "
                                    f"({', '.join(SCHEMA)})")
    for ov in overrides:
        apply_override(tree, ov, file)
    return tree


def load_case(path: str | os.PathLike, overrides: Iterable[str] = ()) -> Case:
    """Read, override and validate a case file.  Raises ConfigError (one line)."""
    file = str(path)
    tree = load_tree(path, overrides)
    if not tree:
        raise ConfigError(file, "", "the case file is empty")
    return _V(file).case(tree)


def json_schema_text() -> str:
    """docs/case_schema.json as committed: json_schema(), indented, with a final newline."""
    import json

    return json.dumps(json_schema(), indent=2) + "\n"


if __name__ == "__main__":  # python -m strainbeam_ros.config --json-schema
    if sys.argv[1:] != ["--json-schema"]:
        sys.exit("usage: python -m strainbeam_ros.config --json-schema")
    sys.stdout.write(json_schema_text())
