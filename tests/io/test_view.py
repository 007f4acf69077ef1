"""`strainbeam view`: the column decoder, the run arrays, the .rrd (verified, its entities and values),
a headless screenshot of it, and the command's errors."""
import os
import re
import signal
import socket
import subprocess
import sys
import time
import urllib.request

import numpy as np
import pytest
import rerun as rr

from mcap_ros2.decoder import DecoderFactory
from mcap.reader import make_reader
from rclpy.serialization import deserialize_message
from strainbeam_msgs.msg import BeamState

from strainbeam_ros.cli import main
from strainbeam_ros.io import beam_run as br
from strainbeam_ros.io import rerun_view as rv
from strainbeam_ros.io.bag.reader import mcap_file
from strainbeam_ros.io.bag_arrays import layout, parse_schema, read_columns
from view_bags import FLAP_HZ, LOAD, LOAD_STEP, real_bag, synthetic_bag

DURATION = 0.3  # s of hale_wing_flap: 31 samples at 100 Hz


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    path = tmp_path_factory.mktemp("view") / "bag"
    real_bag(path, duration=DURATION)
    return path


@pytest.fixture(scope="module")
def rerun_env(tmp_path_factory):
    # the viewer writes its analytics settings under XDG_CONFIG_HOME on first use: keep them here
    cfg = tmp_path_factory.mktemp("xdg")
    return dict(os.environ, XDG_CONFIG_HOME=str(cfg), RUST_LOG="error")


def decoded(bag):
    """{topic: [(log time, mcap_ros2 message, raw bytes, type name)]} read independently of bag_arrays."""
    out = {}
    with open(mcap_file(bag), "rb") as f:
        for schema, channel, msg, dec in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            out.setdefault(channel.topic, []).append((msg.log_time, dec, msg.data, schema.name))
    return out


def flatten(obj, prefix=""):
    """path -> value of every field of a decoded message (sequences of messages indexed as in bag_arrays)."""
    out = {}
    fields = getattr(obj, "__slots__", None) or [k for k in vars(obj) if not k.startswith("_")]
    for name in fields:
        v = getattr(obj, name)
        path = f"{prefix}.{name}" if prefix else name
        if isinstance(v, (list, tuple)) and v and hasattr(v[0], "__dict__") and not isinstance(v[0], str):
            for i, item in enumerate(v):
                out.update(flatten(item, f"{path}[{i}]"))
        elif hasattr(v, "__dict__") and not isinstance(v, (str, bytes)):
            out.update(flatten(v, path))
        else:
            out[path] = v
    return out


def test_columns_equal_mcap_ros2_and_rclpy_for_every_field_of_every_message(bag):
    ref = decoded(bag)
    cols = read_columns(bag)
    assert set(cols) == set(ref)
    assert {"/beam/state", "/beam/poses", "/strain_gauges", "/aero/state", "/body/odom", "/clock",
            "/control_surfaces/command", "/loads/external"} <= set(cols)
    for topic, msgs in ref.items():
        c = cols[topic]
        assert list(c.log_time_ns) == [m[0] for m in msgs]
        flat = [flatten(m[1]) for m in msgs]
        for path in flat[0]:
            values = [f[path] for f in flat]
            if isinstance(values[0], str):
                assert c.strings(path) == values, (topic, path)
            elif isinstance(values[0], (list, tuple)) and values[0] and isinstance(values[0][0], str):
                star = path + "[*]"
                assert c.strings(star) == [list(v) for v in values], (topic, path)
            elif isinstance(values[0], (list, tuple)) and not any(values):
                continue  # a sequence of structs empty in every message (a marker's uv_coordinates): no columns
            elif isinstance(values[0], (list, tuple, bytes)) or hasattr(values[0], "tolist"):
                got = c.ragged(path)
                for g, v in zip(got, values):
                    np.testing.assert_array_equal(g, np.asarray(list(v), dtype=g.dtype))
            else:
                np.testing.assert_array_equal(c.array(path), np.asarray(values).astype(c.array(path).dtype))
        # and rclpy's own deserializer agrees with mcap_ros2 on the same bytes (spot check of the poses)
        if topic == "/beam/state":
            m = deserialize_message(msgs[-1][2], BeamState)
            np.testing.assert_array_equal(c.array("node_poses[*].position.z")[-1], [p.position.z for p in m.node_poses])
            np.testing.assert_array_equal(c.array("strain")[-1], m.strain)


def test_a_changing_layout_is_a_new_group_and_reads_right(tmp_path):
    # JointState commands naming one, then two surfaces: two layouts on one topic
    from sensor_msgs.msg import JointState
    from rclpy.serialization import serialize_message
    from strainbeam_ros.io.bag import BagWriter

    with BagWriter(tmp_path / "b") as b:
        b.add_topic("/c", "sensor_msgs/msg/JointState")
        b.write("/c", 1, serialize_message(JointState(name=["a"], position=[0.5])))
        b.write("/c", 2, serialize_message(JointState(name=["a", "bb"], position=[1.5, -2.0])))
        b.write("/c", 3, serialize_message(JointState(name=["c"], position=[7.0])))
    c = read_columns(tmp_path / "b")["/c"]
    assert len(c.groups) == 2
    assert c.strings("name[*]") == [["a"], ["a", "bb"], ["c"]]
    assert [list(x) for x in c.ragged("position")] == [[0.5], [1.5, -2.0], [7.0]]
    with pytest.raises(ValueError):
        c.array("position")  # ragged: not one array


def test_schema_parsing_reads_arrays_bounds_constants_and_the_package_of_bare_names():
    text = ("uint8 KIND=3\nstring<=8 name  # comment\nfloat64[3] v\nint32[<=4] w\nItem[] items\n"
            "================================================================================\n"
            "MSG: pkg/Item\nHeader header\nbool ok\n")
    t = parse_schema("pkg/msg/Top", text)
    assert [(f.name, f.base, f.array, f.fixed) for f in t["pkg/Top"]] == [
        ("name", "string", False, None), ("v", "float64", True, 3), ("w", "int32", True, None),
        ("items", "pkg/Item", True, None)]
    assert t["pkg/Item"][0].base == "std_msgs/Header"
    with pytest.raises(ValueError):
        layout(t, "pkg/Top", b"\x00\x01\x00\x00\x05")  # cut inside the first length word


def test_run_arrays_are_what_the_message_functions_give_for_each_message(bag):
    # the bridge feeds *_from_msg output to the same Scene: both paths must give the same numbers
    run = br.load_run(bag, case="hale_wing_flap")
    ref = decoded(bag)
    states = [m[1] for m in ref["/beam/state"]]
    assert len(run.t) == len(states) == round(DURATION / 0.01) + 1
    for k in (0, len(states) - 1):
        d = br.beam_from_msg(states[k])
        assert d["t"] == pytest.approx(run.t[k], abs=1e-12)
        np.testing.assert_array_equal(d["positions"], run.positions[k])
        np.testing.assert_array_equal(d["quats"], run.quats[k])
        np.testing.assert_array_equal(d["strain"], run.strain[k])
        np.testing.assert_array_equal(d["velocities"], run.velocities[k])
    assert run.member_names == d["member_names"] and run.member_node_counts == d["member_node_counts"]
    g = br.gauges_from_msg(ref["/strain_gauges"][-1][1])
    assert run.gauges.names == g["names"]
    np.testing.assert_array_equal(run.gauges.strain[-1], g["strain"])
    a = br.aero_from_msg(ref["/aero/state"][-1][1])
    np.testing.assert_array_equal(run.aero[a["member"]].lift[-1], a["lift"])
    np.testing.assert_array_equal(run.aero[a["member"]].inflow[-1], a["inflow"])
    o = br.odom_from_msg(ref["/body/odom"][3][1])
    np.testing.assert_array_equal(run.body.quat[3], o["quat"])
    cmd = br.command_from_msg(ref["/control_surfaces/command"][7][1])
    assert run.surfaces.names == cmd["names"] == ["flap"]
    assert run.surfaces.deflection[7, 0] == pytest.approx(0.1 * np.sin(2 * np.pi * FLAP_HZ * run.t[7]))
    ls = br.loads_from_msg(ref["/loads/external"][0][1])
    assert len(run.loads) == 1 and run.loads[0].t == pytest.approx(LOAD_STEP * 0.01)
    np.testing.assert_array_equal(run.loads[0].loads[0]["force"], ls.loads[0]["force"])
    # an independent value: the run starts from the static aeroelastic state of the 25 m/s wing (the
    # flap at 0), whose tip README and docs give as (15.2812, -0.2069, 4.4125) m in the paper's axes,
    # here in REP-103's (x = B_y, y = -B_x, z = B_z); the root stays at the origin
    np.testing.assert_allclose(run.positions[0, 0], [0.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(run.positions[0, -1], [-0.2069, -15.2812, 4.4125], rtol=0, atol=5e-3)
    # geometry: the root node's frame w_x points along the wing (REP-103 -y), w_y forward, w_z up
    wx, wy, wz = br.section_axes(run.quats[0, 0])
    np.testing.assert_allclose(wx, [0, -1, 0], atol=1e-12)
    assert wy[0] > 0.99 and wz[2] > 0.99
    # tip displacement from the undeformed 16 m wing: the static aeroelastic tip is ~4.4 m up
    d, what = br.tip_displacement(run)
    assert what == "undeformed" and 4.0 < d[0, 2] < 4.8


def rrd_entities(path):
    """{entity path: [record batches]} of the recording (not the blueprint) in an .rrd file."""
    from rerun.chunk import RrdReader

    out = {}
    for chunk in RrdReader(str(path)).store().stream():
        out.setdefault(str(chunk.entity_path), []).append(chunk.to_record_batch())
    return out


def column(batches, name_part):
    """All values of the first column whose name contains `name_part`, over the batches, row by row."""
    rows = []
    for b in batches:
        names = [n for n in b.schema.names if name_part in n]
        if names:
            rows.extend(b.column(names[0]).to_pylist())
    return rows


def test_converted_file_verifies_and_holds_the_run(bag, tmp_path, rerun_env):
    run = br.load_run(bag, case="hale_wing_flap")
    out = tmp_path / "run.rrd"
    sc = rv.save_rrd(run, out)
    r = subprocess.run([rv.viewer_binary(), "rrd", "verify", str(out)], capture_output=True, text=True,
                       env=rerun_env, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    ents = rrd_entities(out)
    for e in ("/world", "/world/beam", "/world/beam/nodes", "/world/beam/tip", "/world/gauges", "/world/body",
              "/world/wing", "/world/surfaces/flap", "/world/aero/lift", "/world/loads", "/plots/tip/z",
              "/plots/gauges/root_bending", "/plots/surfaces/flap", "/plots/inflow/wing/tip"):
        assert e in ents, e
    T, S = len(run.t), run.n_nodes - 1
    # sim_time is a duration timeline in seconds from 0 (not 1970 dates)
    times = column(ents["/world/beam"], "sim_time")
    assert len(times) == T
    secs = np.array([x.total_seconds() if hasattr(x, "total_seconds") else x * 1e-9 for x in times])
    np.testing.assert_allclose(secs, run.t, atol=1e-9)
    # one segment per half element, coloured by kappa_y on the diverging map
    strips = column(ents["/world/beam"], "strips")
    assert len(strips) == T and all(len(s) == S for s in strips)
    colors = np.array(column(ents["/world/beam"], "color")[-1], dtype=np.uint64)
    kappa = run.strain_component("kappa_y")[-1]
    seg_el = np.arange(S) // 2
    expect = rv.strain_colors(kappa[seg_el], sc.strain_limit)
    packed = (expect[:, 0].astype(np.uint64) << 24) | (expect[:, 1].astype(np.uint64) << 16) | \
        (expect[:, 2].astype(np.uint64) << 8) | expect[:, 3]
    np.testing.assert_array_equal(colors, packed)
    assert sc.strain_limit >= np.abs(run.strain_component("kappa_y")).max()
    # the tip series is the tip displacement, the gauges in microstrain
    tip_z = np.concatenate([np.ravel(v) for v in column(ents["/plots/tip/z"], "scalars")])
    np.testing.assert_allclose(tip_z, br.tip_displacement(run)[0][:, 2], rtol=1e-6)
    g = np.concatenate([np.ravel(v) for v in column(ents["/plots/gauges/root_bending"], "scalars")])
    np.testing.assert_allclose(g, 1e6 * run.gauges.strain[:, 0], rtol=1e-6)
    # the external load arrow appears at its step, at the tip, pointing up
    arrows = column(ents["/world/loads"], "vectors")
    assert [len(a) for a in arrows] == [0] * LOAD_STEP + [1] * (T - LOAD_STEP)
    np.testing.assert_allclose(np.array(arrows[-1][0]) / np.linalg.norm(arrows[-1][0]), np.array(LOAD) /
                               np.linalg.norm(LOAD), atol=1e-6)  # a dead load: along its world-frame force
    origins = column(ents["/world/loads"], "origins")
    np.testing.assert_allclose(origins[-1][0], run.positions[-1, run.tip_node], atol=1e-5)
    lift = column(ents["/world/aero/lift"], "vectors")
    assert len(lift[-1]) == len(run.aero["wing"].s)


def beam_pixels(png, colors, region=0.6, tol=30):
    """Pixels of the 3-D view (the left part) within `tol` of one of the beam's segment colours (those
    clearly away from the map's grey middle: grid, text and the wing outline are grey)."""
    import matplotlib.image as mpimg

    img = (mpimg.imread(png)[..., :3] * 255).astype(int)
    h, w, _ = img.shape
    view = img[int(0.05 * h):, :int(region * w)]
    cols = np.unique(np.asarray(colors)[:, :3].astype(int), axis=0)
    cols = cols[cols.max(axis=1) - cols.min(axis=1) > 60]
    assert len(cols), "the beam has no saturated colour to look for"
    d = np.abs(view[:, :, None, :] - cols[None, None]).max(axis=-1).min(axis=-1)
    return int((d <= tol).sum()), view


def test_headless_screenshot_of_the_converted_file_shows_the_beam(bag, tmp_path, rerun_env):
    run = br.load_run(bag, case="hale_wing_flap")
    out = tmp_path / "shot.rrd"
    rv.save_rrd(run, out, panels=False)
    sc = rv.Scene.from_run(run)
    png = rv.screenshot(out, tmp_path / "shot.png", time_s=run.t[-1], env=rerun_env)
    seg_el = np.arange(run.n_nodes - 1) // 2
    colors = rv.strain_colors(run.strain_component("kappa_y")[-1][seg_el], sc.strain_limit)
    n, view = beam_pixels(png, colors)
    assert view.std() > 5  # not a blank image
    assert n > 0.003 * view.shape[0] * view.shape[1], n  # the coloured reference line is there
    # control: the same scene without the beam segments has (almost) none of those colours
    out2 = tmp_path / "nobeam.rrd"
    rec = rv.recording()
    rec.save(str(out2), default_blueprint=sc.blueprint(False))
    sc.log_static(rec)
    rec.send_columns("world/beam/tip", indexes=rv._time(run.t), columns=rr.Points3D.columns(
        positions=run.positions[:, run.tip_node]))
    rec.flush()
    rec.disconnect()
    n2, _ = beam_pixels(rv.screenshot(out2, tmp_path / "nobeam.png", time_s=run.t[-1], env=rerun_env), colors)
    assert n2 < 0.1 * n, (n, n2)


def test_view_save_writes_the_file_and_bad_bags_are_one_line_exit_2(bag, tmp_path, capsys):
    out = tmp_path / "v.rrd"
    assert main(["view", str(bag), "--save", str(out), "--case", "hale_wing_flap"]) == 0
    assert out.is_file() and out.stat().st_size > 10_000
    assert "31 samples" in capsys.readouterr().out
    # the folder `strainbeam simulate --out DIR` writes (DIR/bag) is taken for its bag
    assert main(["view", str(bag.parent), "--save", str(out)]) == 0
    assert "31 samples" in capsys.readouterr().out
    bad_file = tmp_path / "not_a_bag.mcap"
    bad_file.write_text("hello")
    empty = tmp_path / "empty"
    empty.mkdir()
    from strainbeam_ros.io.bag import BagWriter
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock

    with BagWriter(tmp_path / "clock_only") as b:
        b.add_topic("/clock", "rosgraph_msgs/msg/Clock")
        b.write("/clock", 0, serialize_message(Clock()))
    cases = {tmp_path / "missing": "no bag at", bad_file: "not an MCAP file", empty: "expected one .mcap file",
             tmp_path / "clock_only": "no strainbeam_msgs/msg/BeamState or geometry_msgs/msg/PoseArray topic"}
    for path, why in cases.items():
        assert main(["view", str(path), "--save", str(tmp_path / "x.rrd")]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("strainbeam: error: view: ") and why in err, err
        assert "Traceback" not in err
    assert main(["view", str(bag), "--save", str(tmp_path / "x.txt")]) == 2
    assert ".rrd" in capsys.readouterr().err
    assert main(["view", str(bag), "--save", str(tmp_path / "y.rrd"), "--case", "no_such_case"]) == 2
    assert capsys.readouterr().err.count("\n") == 1


def test_a_truncated_bag_views_what_is_readable(tmp_path, capsys):
    synthetic_bag(tmp_path / "s", n=400, chunk_size=30_000)  # several chunks
    data = mcap_file(tmp_path / "s").read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[:len(data) // 2])  # mid-chunk, no summary, no footer
    assert main(["view", str(cut), "--save", str(tmp_path / "cut.rrd")]) == 0
    n = int(re.search(r"(\d+) samples", capsys.readouterr().out).group(1))
    assert 0 < n < 400
    run = br.load_run(cut)
    np.testing.assert_allclose(run.t, np.arange(n) * 0.01, atol=1e-12)  # every sample before the cut, in order


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_view_web_serves_on_loopback_only_and_stops_on_sigint(bag, tmp_path, rerun_env):
    web, grpc = _free_port(), _free_port()
    proc = subprocess.Popen([sys.executable, "-m", "strainbeam_ros.cli", "view", str(bag), "--web", "--web-port",
                             str(web), "--grpc-port", str(grpc)], env=rerun_env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    try:
        body, t_end = None, time.monotonic() + 60
        while time.monotonic() < t_end and body is None and proc.poll() is None:
            try:
                body = urllib.request.urlopen(f"http://127.0.0.1:{web}/", timeout=2).read()
            except OSError:
                time.sleep(0.3)
        assert body and b"<html" in body.lower()
        listening = subprocess.run(["ss", "-ltnH"], capture_output=True, text=True).stdout
        ours = [ln.split()[3] for ln in listening.splitlines() if ln.split()[3].endswith((f":{web}", f":{grpc}"))]
        assert ours and all(a.startswith("127.0.0.1:") for a in ours), ours
    finally:
        proc.send_signal(signal.SIGINT)
        out = proc.communicate(timeout=30)[0]
    assert proc.returncode == 0, out
    assert "web viewer at http://127.0.0.1:" in out
    def still_listening():
        out = subprocess.run(["ss", "-ltnH"], capture_output=True, text=True).stdout
        return [ln for ln in out.splitlines() if ln.split()[3].endswith(f":{web}")]

    t_end = time.monotonic() + 10  # the viewer child may take a moment to close its socket
    while still_listening() and time.monotonic() < t_end:
        time.sleep(0.05)
    assert not still_listening()  # the server is gone


def test_view_streams_to_the_running_native_viewer(bag, tmp_path, rerun_env):
    # a headless viewer stands in for the user's: `view` without --save/--web sends the run to it
    from rerun.experimental import ViewerClient

    port = _free_port()
    viewer = rv.start_viewer(["--headless", "--port", port, "--hide-welcome-screen"], port, env=rerun_env)
    try:
        env = dict(rerun_env, DISPLAY=":99")
        r = subprocess.run([sys.executable, "-m", "strainbeam_ros.cli", "view", str(bag), "--viewer-port", str(port),
                            "--case", "hale_wing_flap"], env=env, capture_output=True, text=True, timeout=60)
        assert r.returncode == 0, r.stderr
        assert "31 samples, t = 0..0.3 s sent to the rerun viewer" in r.stdout
        client = ViewerClient.connect(f"rerun+http://127.0.0.1:{port}/proxy")
        want = {"/world/beam", "/world/gauges", "/plots/tip/z"}
        t_end, paths = time.monotonic() + 30, set()
        while not want <= paths and time.monotonic() < t_end:  # a stream is still arriving when it appears
            time.sleep(0.2)
            if client.get_state().recordings:
                schema = client.get_recording_schema(paths_only=True)
                paths = {e.entity_path for e in schema.entities}
        assert want <= paths, paths
        sim = [tl for tl in schema.timelines if tl.name == "sim_time"]
        assert sim and sim[0].time_type == "duration" and sim[0].start == 0 and sim[0].end == 300_000_000
    finally:
        rv.stop_viewer(viewer)
    # no viewer and none can start (no X server behind DISPLAY): one line, exit 2
    r = subprocess.run([sys.executable, "-m", "strainbeam_ros.cli", "view", str(bag), "--viewer-port",
                        str(_free_port())], env=dict(rerun_env, DISPLAY=":99"), capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "the rerun viewer stopped" in r.stderr, r.stderr


def test_case_from_the_bag_custom_data(tmp_path):
    synthetic_bag(tmp_path / "s", n=20, custom_data={"case": "cantilever_1m", "overrides": '["structure.elements=2"]'})
    run = br.load_run(tmp_path / "s")
    assert run.case is not None and run.case.structure.members[0].elements == 2
    d, what = br.tip_displacement(run)
    assert what == "undeformed"
    np.testing.assert_allclose(d[:, 2], run.positions[:, -1, 2], atol=1e-12)  # undeformed tip at z = 0


def test_the_view_and_plot_code_imports_no_ros():
    # io/ is a plain library (the bridge in ros/ is the only ROS side of looking at runs)
    code = ("import sys, strainbeam_ros.io.rerun_view, strainbeam_ros.io.plots, strainbeam_ros.io.beam_run, "
            "strainbeam_ros.io.bag_arrays, strainbeam_ros.commands.view, strainbeam_ros.commands.plot\n"
            "bad = [m for m in sys.modules if m.split('.')[0] in ('rclpy', 'rosidl_runtime_py', 'rpyutils', "
            "'geometry_msgs', 'strainbeam_msgs', 'std_msgs', 'sensor_msgs')]\n"
            "print(bad); sys.exit(1 if bad else 0)\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
