"""A scene lit only by constant / environment emitters (issue 15 item 9): `compare` has no
hard shadow to compare and says so in one line naming what the scene has (exit 2, design.md:
bad input for this command); `ao` runs on it as on any scene."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cli_in_process import run

SCENE = """<scene version="3.0.0">
    <sensor type="perspective">
        <float name="fov" value="50"/>
        <transform name="to_world"><lookat origin="3, 3, 4" target="0, 0.3, 0" up="0, 1, 0"/></transform>
        <film type="hdrfilm"><integer name="width" value="32"/><integer name="height" value="24"/></film>
    </sensor>
    EMITTER
    <shape type="rectangle"><transform name="to_world"><scale value="3"/><rotate x="1" angle="-90"/></transform></shape>
    <shape type="cube"><transform name="to_world"><scale value="0.4"/><translate y="0.4"/></transform></shape>
</scene>
"""


EMITTERS = {"constant": '<emitter type="constant"/>',
            "envmap": '<emitter type="envmap"><string name="filename" value="sky.exr"/></emitter>'}


def _write(tmp_path, kind):
    import OpenEXR

    sky = np.ones((4, 8), np.float32)
    with OpenEXR.File({"compression": OpenEXR.NO_COMPRESSION}, {"R": sky, "G": sky, "B": sky}) as f:
        f.write(str(tmp_path / "sky.exr"))
    (tmp_path / "sky_only.xml").write_text(SCENE.replace("EMITTER", EMITTERS[kind]))
    return tmp_path / "sky_only.xml"


@pytest.mark.parametrize("kind", sorted(EMITTERS))
def test_compare_says_which_lights_and_points_at_ao(tmp_path, kind):
    scene = _write(tmp_path, kind)
    code, out, err = run(["compare", str(scene), "--reference", str(tmp_path / "ref"),
                          "--json", str(tmp_path / "r.json")])
    assert code == 2
    assert err.strip() == (f"shadowcheck: error: {scene}: no shadow-casting light (has: {kind}); "
                           "`shadowcheck ao` compares ambient occlusion for this scene")
    assert not (tmp_path / "r.json").exists()


@pytest.mark.parametrize("kind", sorted(EMITTERS))
def test_ao_runs_on_it(tmp_path, kind):
    scene = _write(tmp_path, kind)
    code, out, err = run(["ao", str(scene), "--truth-samples", "16", "--reference", str(tmp_path / "ref"),
                          "--json", str(tmp_path / "ao.json")])
    assert code == 0, err
    record = json.loads((tmp_path / "ao.json").read_text())
    assert record["truth"]["samples"] == 16
    assert 0.0 <= record["metrics"]["rmse"] <= 1.0
