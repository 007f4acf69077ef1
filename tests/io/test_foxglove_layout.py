"""The shipped Foxglove layout: valid, and every topic and field it plots exists in what the service publishes."""
import json
import re

from strainbeam_ros.io.bag.types import fields, split_type
from strainbeam_ros.ros import outputs

LAYOUT = "config/foxglove/strainbeam_layout.json"
PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32", "uint32",
              "int64", "uint64", "string", "wstring"}


def _ids(node):
    if isinstance(node, str):
        return {node}
    return _ids(node["first"]) | _ids(node["second"])


def _resolve(type_name, path):
    """The field chain of a message path (`a.b[:].c`) through the type's definitions: the last field's type."""
    for name in path:
        pkg, _ = split_type(type_name)
        match = [tok for tok, field, _ in fields(type_name) if field == name]
        assert match, f"{type_name} has no field {name!r}"
        tok = re.sub(r"\[.*\]$", "", match[0])
        if tok in PRIMITIVES:
            return tok
        type_name = tok if "/" in tok else f"{pkg}/{tok}"
        if "/msg/" not in type_name:
            p, t = type_name.split("/")
            type_name = f"{p}/msg/{t}"
    return type_name


def test_the_layout_plots_only_what_the_service_publishes(repo_root):
    layout = json.loads((repo_root / LAYOUT).read_text())
    panels = layout["configById"]
    assert _ids(layout["layout"]) == set(panels)
    published = {("/" + t).replace("//", "/"): ty for t, ty in outputs.TOPIC_TYPES.items()}
    published["/diagnostics"] = "diagnostic_msgs/msg/DiagnosticArray"
    plotted = [p["value"] for c in panels.values() for p in c.get("paths", [])]
    assert plotted
    for value in plotted:
        topic, _, rest = value.partition(".")
        assert topic in published, value
        chain = [re.sub(r"\[.*?\]", "", part) for part in rest.split(".")]
        assert _resolve(published[topic], chain) in PRIMITIVES, value
    assert set(panels["3D!beam"]["topics"]) <= set(published)
    assert panels["3D!beam"]["followTf"] == "world"
    assert panels["RawMessages!diag"]["topicPath"] in published
