"""The rover and pit MJCF: every element named, Menagerie layout, the terrain from terrain.py, no warnings."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pytest

from selfrescue_mj.core import terrain
from selfrescue_mj.envs import assets
from selfrescue_mj.envs.pit_escape import N_SUBSTEPS

NAMED = {
    "body": mujoco.mjtObj.mjOBJ_BODY, "joint": mujoco.mjtObj.mjOBJ_JOINT, "geom": mujoco.mjtObj.mjOBJ_GEOM,
    "site": mujoco.mjtObj.mjOBJ_SITE, "camera": mujoco.mjtObj.mjOBJ_CAMERA, "light": mujoco.mjtObj.mjOBJ_LIGHT,
    "material": mujoco.mjtObj.mjOBJ_MATERIAL, "texture": mujoco.mjtObj.mjOBJ_TEXTURE,
    "hfield": mujoco.mjtObj.mjOBJ_HFIELD, "tendon": mujoco.mjtObj.mjOBJ_TENDON,
    "actuator": mujoco.mjtObj.mjOBJ_ACTUATOR, "sensor": mujoco.mjtObj.mjOBJ_SENSOR, "key": mujoco.mjtObj.mjOBJ_KEY,
}
COUNTS = {"body": "nbody", "joint": "njnt", "geom": "ngeom", "site": "nsite", "camera": "ncam", "light": "nlight",
          "material": "nmat", "texture": "ntex", "hfield": "nhfield", "tendon": "ntendon", "actuator": "nu",
          "sensor": "nsensor", "key": "nkey"}
MENAGERIE_ORDER = ["compiler", "option", "default", "asset", "worldbody", "tendon", "actuator", "sensor", "keyframe"]
SCALES = (terrain.DEFAULT_SCALE, 2.5)


def models():
    """Every model the project compiles: the rover alone, the scene, and the scene at another S."""
    yield "rover.xml", mujoco.MjModel.from_xml_path(str(assets.model_path(assets.ROVER)))
    for scale in SCALES:
        yield f"scene S={scale}", assets.load_pit(scale)


@pytest.mark.parametrize("name,model", list(models()), ids=lambda v: v if isinstance(v, str) else "")
def test_every_element_is_named(name, model):
    unnamed = [
        f"{kind} {i}"
        for kind, obj in NAMED.items()
        for i in range(getattr(model, COUNTS[kind]))
        if not (kind == "body" and i == 0) and not mujoco.mj_id2name(model, obj, i)
    ]
    assert not unnamed, f"{name}: unnamed {unnamed}"


def test_scene_has_the_elements_the_issue_lists():
    model = assets.load_pit()
    for kind, name in [("hfield", "pit"), ("geom", "pit"), ("geom", "wall"), ("site", "goal"), ("camera", "side"),
                       ("camera", "track"), ("key", "home"), ("actuator", "throttle"), ("joint", "root")]:
        assert mujoco.mj_name2id(model, NAMED[kind], name) >= 0, (kind, name)
    assert model.nlight >= 1
    assert model.jnt_type[model.joint("root").id] == mujoco.mjtJoint.mjJNT_FREE
    assert model.nu == 1  # one throttle


@pytest.mark.parametrize("filename", [assets.ROVER, assets.SCENE])
def test_top_level_elements_follow_menagerie_order(filename):
    tags = [child.tag for child in ET.parse(assets.model_path(filename)).getroot() if child.tag in MENAGERIE_ORDER]
    assert tags == sorted(tags, key=MENAGERIE_ORDER.index)


def test_default_classes_separate_visual_and_collision_geoms():
    model = assets.load_pit()
    rover_geoms = [g for g in range(model.ngeom) if model.body_rootid[model.geom_bodyid[g]] == model.body("chassis").id]
    for g in rover_geoms:
        name = model.geom(g).name
        if name.endswith("visual"):
            assert (model.geom_group[g], model.geom_contype[g], model.geom_conaffinity[g]) == (2, 0, 0), name
        else:
            assert model.geom_group[g] == 3 and model.geom_contype[g] > 0, name
    for axle in ("front_axle", "rear_axle"):
        joint = model.joint(axle)
        assert joint.type[0] == mujoco.mjtJoint.mjJNT_HINGE and np.allclose(joint.axis, [0, 1, 0])


@pytest.mark.slow
def test_scene_xml_is_what_make_terrain_writes(script):
    assert "up to date" in script("make_terrain.py", "--check").stdout


@pytest.mark.parametrize("scale", SCALES)
def test_heightfield_surface_is_s_times_pit_height(scale):
    model = assets.load_pit(scale)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    world_only = np.array([1, 0, 0, 0, 0, 0], dtype=np.uint8)  # group 0: the pit's geoms, not the rover
    geomid = np.zeros(1, dtype=np.int32)
    # Between columns the surface is a chord: off the profile by at most curvature * spacing^2 / 8.
    chord = 3.0 * (terrain.PIT_COLUMN_SPACING * scale) ** 2 / scale / 8.0
    for x in np.linspace(-1.05, 0.95, 41):  # the end wall leans over x < -1.1
        top = np.array([scale * x, 0.2, 10.0 * scale])
        distance = mujoco.mj_ray(model, data, top, np.array([0.0, 0.0, -1.0]), world_only, 1, -1, geomid)
        assert model.geom(geomid[0]).name == "pit"
        assert top[2] - distance == pytest.approx(scale * float(terrain.pit_height(x)), abs=chord + 1e-6)


@pytest.mark.parametrize("scale", SCALES)
def test_wall_goal_plateau_and_timestep_follow_the_scale(scale):
    model = assets.load_pit(scale, N_SUBSTEPS)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    assert data.site("goal").xpos[0] == pytest.approx(scale * terrain.X_GOAL)
    # The wall's face (its +x side) passes through the terrain at x = X_MIN.
    wall = model.geom("wall")
    face = data.geom("wall").xpos + data.geom("wall").xmat.reshape(3, 3)[:, 0] * wall.size[0]
    foot = np.array([scale * terrain.X_MIN, 0.0, scale * float(terrain.pit_height(terrain.X_MIN))])
    normal = data.geom("wall").xmat.reshape(3, 3)[:, 0]
    assert abs(np.dot(foot - face, normal)) < 1e-9
    assert model.opt.timestep == pytest.approx(terrain.decision_period(scale) / N_SUBSTEPS, rel=1e-12)
    home = model.key("home").qpos
    assert home[0] == pytest.approx(scale * terrain.X_BOTTOM)


def test_scaling_moves_the_pit_but_not_the_rover():
    small, default = assets.load_pit(2.0), assets.load_pit()
    assert np.allclose(small.hfield_size[0], default.hfield_size[0] / 2)
    assert np.allclose(small.hfield_data, default.hfield_data)
    for geom in ("front_left_wheel", "bumper", "chassis_collision"):
        assert np.array_equal(small.geom(geom).size, default.geom(geom).size)
    assert small.opt.timestep == pytest.approx(default.opt.timestep * math.sqrt(0.5))
    with pytest.raises(ValueError):
        assets.load_pit(0.0)


def test_xml_timestep_is_the_decision_period_over_the_substeps():
    model = mujoco.MjModel.from_xml_path(str(assets.model_path(assets.SCENE)))
    assert model.opt.timestep == pytest.approx(terrain.decision_period() / N_SUBSTEPS, rel=1e-9)


def test_full_throttle_pushes_with_four_tenths_of_the_weight():
    model = assets.load_pit()
    weight = model.body_subtreemass[model.body("chassis").id] * -model.opt.gravity[2]
    radius = model.geom("front_left_wheel").size[0]
    total_torque = model.actuator("throttle").gear[0]  # tendon coefs 1/2 + 1/2: total wheel torque
    assert model.tendon("throttle").id >= 0
    assert total_torque / radius == pytest.approx(terrain.THRUST_TO_WEIGHT * weight, rel=1e-3)


@pytest.mark.slow
@pytest.mark.parametrize("scale", SCALES)
def test_ten_seconds_of_random_throttle_raise_no_warning_and_no_nan(scale):
    model = assets.load_pit(scale, N_SUBSTEPS)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    rng = np.random.default_rng(0)
    for _ in range(int(10.0 / (model.opt.timestep * N_SUBSTEPS))):
        data.ctrl[0] = rng.choice([-1.0, 0.0, 1.0])
        mujoco.mj_step(model, data, nstep=N_SUBSTEPS)
    assert [w.number for w in data.warning] == [0] * len(data.warning)
    assert np.isfinite(data.qpos).all() and np.isfinite(data.qvel).all()


def test_the_loaders_copies_of_rover_xml_numbers_match_it():
    # assets keeps the tyres' friction and the rover's half width for the options' defaults and
    # ranges; rover.xml is their source.
    model = assets.load_pit()
    wheel = model.geom("front_left_wheel")
    assert wheel.friction[0] == assets.TYRE_FRICTION
    assert abs(model.body("front_axle").pos[1] + wheel.pos[1]) + wheel.size[0] == pytest.approx(assets.ROVER_HALF_WIDTH)
