"""sim3d's committed MJCF (sim3d/models/bioloid/): fresh, loadable, and sim3d's own model."""
from __future__ import annotations

import importlib.util
import shutil
import subprocess

import sim3d  # noqa: F401  (the GL backend, before mujoco is imported: see conftest.py)
import mujoco
import numpy as np
import pytest

from sim2d.robot import NOMINAL
from sim3d import make_models as MM
from sim3d import mjcf as X
from sim3d import terrain as T
from sim3d.model import robot3d


def _saved(m: mujoco.MjModel) -> bytes:
    buf = np.zeros(mujoco.mj_sizeModel(m), np.uint8)
    mujoco.mj_saveModel(m, None, buf)
    return buf.tobytes()


def _in_memory(terrain: str) -> mujoco.MjModel:
    """The model Bioloid3D(terrain) compiles for the nominal robot."""
    return X.compile_mjcf(X.mjcf(robot3d(NOMINAL), X.scene_for(terrain, T.slope_for(terrain, None))))


def test_the_committed_files_are_what_the_generator_writes_now():
    assert MM.stale_files() == [], "sim3d/models/bioloid is stale: run `make gen`"
    assert sorted(p.name for p in MM.MODEL_DIR.glob("*.xml")) == sorted(
        [MM.ROBOT_FILE] + [MM.scene_file(t) for t in T.TERRAINS])


@pytest.mark.parametrize("terrain", T.TERRAINS)
def test_a_scene_file_loads_as_sim3ds_model_plus_its_stand_keyframe(terrain):
    path = MM.MODEL_DIR / MM.scene_file(terrain)
    loaded = mujoco.MjModel.from_xml_path(str(path))
    ref = _in_memory(terrain)
    assert (loaded.nq, loaded.nv, loaded.nu, loaded.nbody, loaded.ngeom, loaded.nsensor) == \
        (ref.nq, ref.nv, ref.nu, ref.nbody, ref.ngeom, ref.nsensor)
    assert np.array_equal(loaded.body_mass, ref.body_mass)
    assert np.array_equal(loaded.geom_size, ref.geom_size)
    assert loaded.nkey == 1 and ref.nkey == 0
    # without its keyframe the file's model is sim3d's, every byte of the compiled model
    spec = mujoco.MjSpec.from_file(str(path))
    assert [k.name for k in spec.keys] == [MM.KEYFRAME]
    spec.delete(spec.keys[0])
    assert _saved(spec.compile()) == _saved(ref)


def test_the_stand_keyframe_stands_the_robot_on_the_floor():
    m = mujoco.MjModel.from_xml_path(str(MM.MODEL_DIR / MM.scene_file("flat")))
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, MM.KEYFRAME))
    mujoco.mj_forward(m, d)
    pads = [i for i in range(m.ngeom) if m.geom(i).name.startswith("pad_")]
    bottoms = d.geom_xpos[pads, 2] - m.geom_size[pads, 0]
    assert len(pads) == 8 and abs(bottoms.min()) < 2e-6 and bottoms.max() < 1e-3   # both feet down
    assert d.qpos[2] > 0.1                                                          # torso above them


def test_the_robot_file_loads_alone_with_the_scenes_robot():
    robot = mujoco.MjModel.from_xml_path(str(MM.MODEL_DIR / MM.ROBOT_FILE))
    scene = _in_memory("flat")
    assert (robot.nq, robot.nu, robot.nbody) == (scene.nq, scene.nu, scene.nbody)
    assert np.array_equal(robot.body_mass, scene.body_mass)
    assert robot.ngeom == scene.ngeom - 1          # all but the floor


def test_the_check_reports_a_stale_missing_or_extra_file(tmp_path):
    shutil.copytree(MM.MODEL_DIR, tmp_path, dirs_exist_ok=True)
    assert MM.stale_files(tmp_path) == []
    altered = tmp_path / MM.scene_file("uphill")
    altered.write_text(altered.read_text().replace('rgba="0.8 0.8 0.8 1"', 'rgba="0.8 0.8 0.7 1"'))
    (tmp_path / MM.scene_file("seesaw")).unlink()
    (tmp_path / "scene_stairs.xml").write_text("<mujoco/>\n")
    assert MM.stale_files(tmp_path) == [MM.scene_file("uphill"), MM.scene_file("seesaw"), "scene_stairs.xml"]
    assert MM.write_files(tmp_path) == [MM.scene_file("uphill"), MM.scene_file("seesaw"), "scene_stairs.xml"]
    assert MM.stale_files(tmp_path) == []
    assert sorted(p.name for p in tmp_path.glob("*.xml")) == sorted(p.name for p in MM.MODEL_DIR.glob("*.xml"))


def test_a_changed_generator_input_makes_the_committed_files_stale(tmp_path, monkeypatch, capsys):
    heavier = NOMINAL.replace("thigh.mass_kg", NOMINAL.thigh.mass_kg * 1.1)
    assert MM.stale_files(files=MM.generated_files(heavier)) == [MM.ROBOT_FILE]   # the keyframe keeps
    longer = NOMINAL.replace("shank.length_m", NOMINAL.shank.length_m * 1.1)
    assert MM.stale_files(files=MM.generated_files(longer)) == \
        [MM.ROBOT_FILE] + [MM.scene_file(t) for t in T.TERRAINS]                   # ... or stands taller
    # the command's --check on a directory written from another input fails, naming the file
    MM.write_files(tmp_path, MM.generated_files(heavier))
    monkeypatch.setattr(MM, "MODEL_DIR", tmp_path)
    assert MM.main(["--check"]) == 1
    assert MM.ROBOT_FILE in capsys.readouterr().err
    assert MM.main([]) == 0 and MM.main(["--check"]) == 0


def test_protocol_generate_writes_and_checks_the_models_too(monkeypatch):
    """`make gen` / `make gen-check` (protocol/generate.py [--check]) run sim3d.make_models in the
    same mode as the protocol's derived outputs."""
    spec = importlib.util.spec_from_file_location("protocol_generate", MM.ROOT / "protocol" / "generate.py")
    generate = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(generate)
    calls = []
    monkeypatch.setattr(subprocess, "run", lambda cmd, cwd: calls.append(cmd[1:]) or subprocess.CompletedProcess(cmd, 0))
    assert generate.derived_outputs(check=True) == 0
    assert generate.derived_outputs(check=False) == 0
    assert ["-m", "sim3d.make_models", "--check"] in calls and ["-m", "sim3d.make_models"] in calls
