"""Property: whatever the scene file and the options, the tool either succeeds
(exit 0, stderr only one-line warnings) or exits 2 with exactly one stderr line,
never anything else (no traceback, no exit 1, no abort).

Scene files are mutated at the element level (delete, duplicate, re-tag,
re-type, alter attributes with NaN / huge / negative / garbage values) and at
the text level (truncation); options are drawn from valid and invalid values.
The pipeline runs in-process (`shadowcheck.cli.main`, standalone args, SystemExit
caught, stderr captured at the file-descriptor level so C++ output counts too)
at 32x24 with 64-texel maps; a few mutated cases also run in subprocesses,
where a Dr.Jit or driver abort would show as a signal exit code.
"""

from __future__ import annotations

import copy
import json
import random
import struct
import subprocess
import sys
import xml.etree.ElementTree as ET

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

BASE = """<scene version="3.0.0">
    <sensor type="perspective" id="cam">
        <float name="fov" value="45"/>
        <float name="near_clip" value="0.1"/>
        <float name="far_clip" value="50"/>
        <transform name="to_world"><lookat origin="5, 4, 6" target="0, 0.4, 0" up="0, 1, 0"/></transform>
        <film type="hdrfilm"><integer name="width" value="32"/><integer name="height" value="24"/></film>
    </sensor>
    <emitter type="spot" id="spot">
        <float name="cutoff_angle" value="30"/>
        <transform name="to_world"><lookat origin="-3, 5, 2" target="0, 0, 0" up="0, 1, 0"/></transform>
    </emitter>
    <emitter type="directional" id="sun"><vector name="direction" value="0.4, -1, -0.3"/></emitter>
    <emitter type="point" id="lamp"><point name="position" value="1, 3, 1"/></emitter>
    <shape type="rectangle" id="ground">
        <transform name="to_world"><scale value="4"/><rotate x="1" angle="-90"/></transform>
    </shape>
    <shape type="cube" id="box">
        <transform name="to_world"><scale value="0.5"/><translate x="-1" y="0.5" z="-1"/></transform>
    </shape>
    <shape type="sphere" id="ball"><point name="center" x="1" y="0.6" z="0.5"/><float name="radius" value="0.6"/></shape>
    <shape type="ply" id="tri"><string name="filename" value="tri.ply"/></shape>
</scene>
"""
TRI_PLY_VERTICES = [(-0.5, 1.5, 0.0), (0.5, 1.5, 0.0), (0.0, 2.0, 0.3), (0.0, 2.0, 0.3)]
TRI_PLY_FACES = [(0, 1, 2), (1, 2, 3)]  # the second is degenerate (repeated vertex)

TINY = ["--width", "32", "--height", "24", "--resolution", "64"]
VALUES = st.one_of(
    st.sampled_from(["nan", "inf", "-inf", "1e30", "-1e30", "1e-30", "0", "-1", "-0.5", "", "abc", "1,2", "1e9", "3.4e38",
                     "100000", "0, 0, 0", "nan, nan, nan", "1e30, 0, 0", "90", "180", "0.0001", "true", "ply", "sphere"]),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-10**6, 10**6).map(str),
)
TAGS = ["float", "integer", "string", "point", "vector", "transform", "shape", "emitter", "sensor", "film", "rgb",
        "boolean", "scale", "translate", "rotate", "lookat", "matrix", "bogus"]
PLUGINS = ["sphere", "cube", "rectangle", "disk", "cylinder", "ply", "obj", "spot", "point", "directional", "constant",
           "area", "perspective", "orthographic", "thinlens", "hdrfilm", "instance", "nonsense"]
OPTIONS = st.lists(
    st.sampled_from([
        ("--method", "uniform"), ("--method", "lispsm"), ("--method", "pssm"), ("--method", "lispsm-pssm"), ("--method", "x"),
        ("--resolution", "0"), ("--resolution", "16"), ("--resolution", "100000"), ("--resolution", "-5"),
        ("--cascades", "0"), ("--cascades", "1"), ("--cascades", "8"), ("--cascades", "9"),
        ("--split-lambda", "nan"), ("--split-lambda", "-1"), ("--split-lambda", "1"), ("--lispsm-n", "0"), ("--lispsm-n", "1e30"),
        ("--lispsm-n", "0.01"), ("--bias-constant", "nan"), ("--bias-constant", "-1e9"), ("--bias-constant", "1e6"),
        ("--bias-slope", "inf"), ("--bias-slope", "-3"), ("--bias-world", "-1"), ("--bias-world", "10"),
        ("--bias-normal", "-1"), ("--bias-normal", "100"), ("--filter", "pcf"), ("--filter", "box"),
        ("--pcf-size", "-1"), ("--pcf-size", "0"), ("--pcf-size", "15"), ("--pcf-size", "16"),
        ("--receiver-plane",), ("--snap-texels",), ("--width", "0"), ("--width", "1"), ("--width", "12"),
        ("--height", "1"), ("--height", "100000"), ("--sensor", "1"), ("--sensor", "-1"),
        ("--light", "1"), ("--light", "2"), ("--light", "3"), ("--light", "-1"),
    ]),
    max_size=3,
)


def tri_ply() -> bytes:
    header = (f"ply\nformat binary_little_endian 1.0\nelement vertex {len(TRI_PLY_VERTICES)}\nproperty float x\n"
              f"property float y\nproperty float z\nelement face {len(TRI_PLY_FACES)}\n"
              "property list uchar int vertex_indices\nend_header\n").encode()
    return (header + b"".join(struct.pack("<3f", *v) for v in TRI_PLY_VERTICES)
            + b"".join(struct.pack("<B3i", 3, *f) for f in TRI_PLY_FACES))


class HypothesisChoices:
    """Choices drawn by hypothesis (shrinkable)."""

    def __init__(self, data):
        self.data = data

    def integer(self, lo, hi):
        return self.data.draw(st.integers(lo, hi))

    def choice(self, items):
        return self.data.draw(st.sampled_from(items))

    def value(self):
        return self.data.draw(VALUES)


class RandomChoices:
    """The same choices from a seeded random.Random (for the subprocess cases)."""

    def __init__(self, seed):
        self.rng = random.Random(seed)

    def integer(self, lo, hi):
        return self.rng.randint(lo, hi)

    def choice(self, items):
        return self.rng.choice(list(items))

    def value(self):
        return self.rng.choice(["nan", "inf", "-1", "0", "1e30", "", "abc", "1e9", "100000", "nan, nan, nan", "-1e30"])


def mutate(choose, text: str) -> str:
    """Apply 1-3 element-level mutations (and maybe a truncation)."""
    root = ET.fromstring(text)
    for _ in range(choose.integer(1, 3)):
        parents = {child: parent for parent in root.iter() for child in parent}
        nodes = [n for n in root.iter() if n is not root]
        if not nodes:
            break
        node = choose.choice(nodes)
        parent = parents[node]
        op = choose.choice(["delete", "duplicate", "alter", "alter", "alter", "retag", "retype", "add_attr"])
        if op == "delete":
            parent.remove(node)
        elif op == "duplicate":
            parent.insert(list(parent).index(node), copy.deepcopy(node))
        elif op == "alter" and node.attrib:
            node.set(choose.choice(sorted(node.attrib)), choose.value())
        elif op == "retag":
            node.tag = choose.choice(TAGS)
        elif op == "retype":
            node.set("type", choose.choice(PLUGINS))
        elif op == "add_attr":
            node.set(choose.choice(["value", "name", "x", "y", "z", "angle", "id"]), choose.value())
    out = ET.tostring(root, encoding="unicode")
    if choose.integer(0, 9) == 0:
        out = out[: choose.integer(0, len(out))]
    return out


def check_outcome(code, stderr: str, context: str) -> None:
    assert "Traceback" not in stderr, f"{context}\n{stderr}"
    lines = stderr.splitlines()
    assert code in (0, 2), f"exit {code}: {context}\n{stderr}"
    if code == 2:
        assert len(lines) == 1 and lines[0].startswith("shadowcheck: error: "), f"{context}\n{stderr}"
    else:
        bad = [line for line in lines if not line.startswith("shadowcheck: warning: ")]
        assert not bad, f"exit 0 with stray stderr: {context}\n{stderr}"


def run_and_check(args, capfd, outputs, context: str) -> None:
    """Run the CLI in process on args, check its outcome (`check_outcome`), and after a
    refusal (exit 2) that none of `outputs` was written."""
    capfd.readouterr()
    code = run_in_process(args)
    err = capfd.readouterr().err
    check_outcome(code, err, f"args {args}\n--- scene ---\n{context}")
    if code == 2:
        assert not any(o.exists() for o in outputs), "a failed run wrote its output"


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    d = tmp_path_factory.mktemp("fuzz")
    (d / "tri.ply").write_bytes(tri_ply())
    return d


def run_in_process(args) -> int:
    from shadowcheck.cli import main

    try:
        main.main(args=list(args), prog_name="shadowcheck")
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    return 0


def test_base_scene_succeeds(workdir, capfd):
    (workdir / "base.xml").write_text(BASE)
    for light in ("0", "1", "2"):
        code = run_in_process(["compare", str(workdir / "base.xml"), *TINY, "--light", light, "--no-cache",
                               "--reference", str(workdir / "ref"), "--json", str(workdir / "base.json")])
        err = capfd.readouterr().err
        assert code == 0, err
        check_outcome(code, err, "base scene")


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(data=st.data(), options=OPTIONS, command=st.sampled_from(["compare", "compare", "truth"]), images=st.booleans())
def test_mutated_scenes_and_options_never_crash(workdir, capfd, data, options, command, images):
    import shutil

    text = mutate(HypothesisChoices(data), BASE)
    scene = workdir / "mutated.xml"
    scene.write_text(text)
    out = workdir / ("t.npz" if command == "truth" else "r.json")
    out.unlink(missing_ok=True)
    shutil.rmtree(workdir / "out", ignore_errors=True)
    args = [command, str(scene), *TINY, "--reference", str(workdir / "ref")]
    if command == "truth":
        args = [command, str(scene), "--width", "32", "--height", "24", "--reference", str(workdir / "ref"),
                "--out", str(out)]
    else:
        args += [x for opt in options for x in opt] + ["--json", str(out)]
        if images and data.draw(st.integers(0, 3)) == 0:
            args += ["--out", str(workdir / "out")]
    run_and_check(args, capfd, (out, workdir / "out"), text)


def test_mutated_scenes_in_subprocesses(workdir):
    """A handful of mutated cases (fixed seeds) in fresh processes: an abort inside
    Dr.Jit, Embree or the GL driver would be a signal exit here (134, 139), not a
    failed assertion in this process."""
    for k in range(6):
        text = mutate(RandomChoices(k), BASE)
        scene = workdir / f"sub_{k}.xml"
        scene.write_text(text)
        r = subprocess.run([sys.executable, "-m", "shadowcheck", "compare", str(scene), *TINY, "--no-cache",
                            "--reference", str(workdir / "ref"), "--json", str(workdir / f"sub_{k}.json")],
                           capture_output=True, text=True, timeout=300)
        check_outcome(r.returncode, r.stderr, f"subprocess case {k}\n{text}")


# ----------------------------------------------------------------------------- glTF
# The same property for glTF scenes: JSON mutated field by field (delete, replace with a
# value of another type or out of range, truncate lists), as .gltf and inside a .glb with
# a BIN chunk, and the .glb's bytes flipped or cut.

GLTF_VALUES = [None, -1, 0, 1, 3, 7, 5126, 2**40, -1e30, 1e30, 1.5, float("nan"), float("inf"), "abc", "VEC2", "",
               [], [0], [1, 2, 3], {}, {"a": 1}, True]


def _gltf_paths(node, prefix=()):
    """Every (container, key) in a JSON document, depth first."""
    items = node.items() if isinstance(node, dict) else enumerate(node) if isinstance(node, list) else ()
    for key, value in items:
        yield node, key
        yield from _gltf_paths(value, prefix + (key,))


def mutate_gltf(choose, doc: dict) -> dict:
    doc = copy.deepcopy(doc)
    for _ in range(choose.integer(1, 3)):
        paths = list(_gltf_paths(doc))
        if not paths:
            break
        container, key = paths[choose.integer(0, len(paths) - 1)]
        op = choose.choice(["delete", "set", "set", "set"])
        if op == "delete":
            del container[key]
        else:
            container[key] = copy.deepcopy(GLTF_VALUES[choose.integer(0, len(GLTF_VALUES) - 1)])
    return doc


def _glb_of(doc: dict) -> bytes:
    import base64

    import gltf_scenes

    doc = copy.deepcopy(doc)
    blob = b""
    buffers = doc.get("buffers")
    if isinstance(buffers, list) and buffers and isinstance(buffers[0], dict):
        uri = buffers[0].get("uri")
        if isinstance(uri, str) and uri.startswith("data:"):
            blob = base64.b64decode(uri.split(",", 1)[1])
            del buffers[0]["uri"]
    return gltf_scenes.glb_bytes(doc, blob)


def _fence_doc() -> dict:
    """The alpha-mask fence (materials, a texture, a sampler, a PNG in a bufferView) as JSON
    with its buffer as a data URI."""
    import base64

    import gltf_scenes

    gltf, blob = gltf_scenes.mask_fence()
    doc = json.loads(gltf.to_json())
    doc["buffers"] = [{"byteLength": len(blob), "uri": "data:application/octet-stream;base64,"
                       + base64.b64encode(blob).decode()}]
    return doc


def test_base_gltf_succeeds(workdir, capfd):
    import gltf_scenes

    (workdir / "base.gltf").write_text(json.dumps(gltf_scenes.minimal()))
    (workdir / "base.glb").write_bytes(_glb_of(gltf_scenes.minimal()))
    (workdir / "fence.gltf").write_text(json.dumps(_fence_doc()))
    for name in ("base.gltf", "base.glb", "fence.gltf"):
        code = run_in_process(["compare", str(workdir / name), *TINY, "--no-cache", "--reference", str(workdir / "ref"),
                               "--json", str(workdir / "base.json")])
        err = capfd.readouterr().err
        assert code == 0, err


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(data=st.data(), container=st.sampled_from(["gltf", "glb", "glb-bytes"]),
       command=st.sampled_from(["compare", "compare", "truth"]), base=st.sampled_from(["minimal", "fence"]))
def test_mutated_gltf_never_crashes(workdir, capfd, data, container, command, base):
    import gltf_scenes

    choose = HypothesisChoices(data)
    doc = gltf_scenes.minimal() if base == "minimal" else _fence_doc()
    if container != "glb-bytes":
        doc = mutate_gltf(choose, doc)
    scene = workdir / ("mutated.gltf" if container == "gltf" else "mutated.glb")
    if container == "gltf":
        scene.write_text(json.dumps(doc))
    else:
        raw = bytearray(_glb_of(doc))
        if container == "glb-bytes":
            for _ in range(choose.integer(1, 4)):
                raw[choose.integer(0, len(raw) - 1)] = choose.integer(0, 255)
            if choose.integer(0, 3) == 0:
                raw = raw[: choose.integer(0, len(raw))]
        scene.write_bytes(bytes(raw))
    out = workdir / ("t.npz" if command == "truth" else "r.json")
    out.unlink(missing_ok=True)
    args = [command, str(scene), "--width", "32", "--height", "24", "--reference", str(workdir / "ref"),
            "--out" if command == "truth" else "--json", str(out)]
    if command == "compare":
        args += ["--resolution", "64"]
    run_and_check(args, capfd, (out,), json.dumps(doc)[:3000])


# ----------------------------------------------------------------------------- scenes as they come (issue 15)
# The same property for what real scenes carry: -D parameters ($r, with and without defaults),
# shapegroups with nested instances, curves, a mask BSDF, textures and an environment map whose
# files are missing; flags drawn from good and bad -D / -a spellings.

REAL_BASE = """<scene version="3.0.0">
    <default name="r" value="0.4"/>
    <sensor type="perspective" id="cam">
        <float name="fov" value="45"/>
        <transform name="to_world"><lookat origin="5, 4, 6" target="0, 0.4, 0" up="0, 1, 0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm"><integer name="width" value="32"/><integer name="height" value="24"/></film>
    </sensor>
    <emitter type="envmap"><string name="filename" value="missing_sky.exr"/></emitter>
    <emitter type="spot" id="spot">
        <float name="cutoff_angle" value="35"/>
        <transform name="to_world"><lookat origin="-3, 5, 2" target="0, 0, 0" up="0, 1, 0"/></transform>
    </emitter>
    <bsdf type="mask" id="leaf"><float name="opacity" value="1"/>
        <bsdf type="diffuse"><texture type="bitmap" name="reflectance"><string name="filename" value="gone.png"/></texture></bsdf>
    </bsdf>
    <shape type="rectangle" id="ground">
        <transform name="to_world"><scale value="4"/><rotate x="1" angle="-90"/></transform><ref id="leaf"/>
    </shape>
    <shape type="shapegroup" id="post">
        <shape type="cube"><transform name="to_world"><scale value="0.2"/><translate y="0.2"/></transform></shape>
        <shape type="sphere"><point name="center" x="0" y="0.6" z="0"/><float name="radius" value="$r"/></shape>
    </shape>
    <shape type="shapegroup" id="pair">
        <shape type="instance"><ref id="post"/><transform name="to_world"><translate x="-0.6"/></transform></shape>
        <shape type="instance"><ref id="post"/><transform name="to_world"><translate x="0.6"/></transform></shape>
    </shape>
    <shape type="instance" id="front"><ref id="pair"/><transform name="to_world"><rotate y="1" angle="20"/></transform></shape>
    <shape type="linearcurve" id="wire"><string name="filename" value="wire.txt"/></shape>
    <shape type="bsplinecurve" id="hair"><string name="filename" value="hair.txt"/></shape>
</scene>
"""
REAL_PLUGINS = ["shapegroup", "instance", "bsplinecurve", "linearcurve", "mask", "envmap", "bitmap", "twosided",
                "sphere", "cube", "diffuse", "nonsense"]
SCENE_FLAGS = st.lists(st.sampled_from([
    ("-D", "spp=4"), ("-D", "spp=4"), ("-D", "r=0.2"), ("-D", "r=nan"), ("-D", "r=abc"), ("-D", "r="), ("-D", "spp"),
    ("-D", "=4"), ("-D", "spp=-1"), ("-D", "unused=1"), ("-a", "."), ("-a", "no_such_folder"), ("--search-path", ".."),
]), max_size=3)


def mutate_real(choose, text: str) -> str:
    """`mutate`, after re-typing an element to what real scenes use."""
    root = ET.fromstring(text)
    node = choose.choice([n for n in root.iter() if n is not root])
    node.set("type", choose.choice(REAL_PLUGINS))
    return mutate(choose, ET.tostring(root, encoding="unicode"))


def test_real_base_scene_succeeds(workdir, capfd):
    (workdir / "wire.txt").write_text("1 0.05 -1 0.05\n1 1 -1 0.05\n-1 1 1 0.05\n")
    (workdir / "hair.txt").write_text("0 0 0 0.03\n0.1 0.4 0 0.03\n-0.1 0.8 0.1 0.03\n0 1.2 0 0.02\n")
    (workdir / "real.xml").write_text(REAL_BASE)
    code = run_in_process(["compare", str(workdir / "real.xml"), "-D", "spp=4", *TINY, "--no-cache",
                           "--reference", str(workdir / "ref"), "--json", str(workdir / "real.json")])
    err = capfd.readouterr().err
    assert code == 0, err
    check_outcome(code, err, "real base scene")


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(data=st.data(), flags=SCENE_FLAGS)
def test_mutated_real_scenes_and_scene_flags_never_crash(workdir, capfd, data, flags):
    (workdir / "wire.txt").write_text("1 0.05 -1 0.05\n1 1 -1 0.05\n-1 1 1 0.05\n")
    (workdir / "hair.txt").write_text("0 0 0 0.03\n0.1 0.4 0 0.03\n-0.1 0.8 0.1 0.03\n0 1.2 0 0.02\n")
    text = mutate_real(HypothesisChoices(data), REAL_BASE) if data.draw(st.booleans()) else REAL_BASE
    scene = workdir / "real_mutated.xml"
    scene.write_text(text)
    out = workdir / "real_r.json"
    out.unlink(missing_ok=True)
    args = ["compare", str(scene), *[x for f in flags for x in f], *TINY, "--reference", str(workdir / "ref"),
            "--json", str(out)]
    run_and_check(args, capfd, (out,), text)
