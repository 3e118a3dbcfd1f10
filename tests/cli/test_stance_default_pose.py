"""``gains`` and ``verify`` on a stance preset stand the raised legs in the preset's default
configuration (the first of ``stance.configs`` within the joint limits) and say which, with the
torso height; ``--support`` errors name the option, not the preset's key."""

from __future__ import annotations

import json
import math

import mujoco
import numpy as np
import pytest
import yaml
from builders import MODELS, run_cli

from velgain_cli import stance as S


def _configs(robot: str) -> dict[str, dict[str, float]]:
    """The preset's configurations from its YAML, read here ('deg' values in radians)."""
    raw = yaml.safe_load((MODELS / "stance" / f"{robot}.yaml").read_text())["stance"]["configs"]
    return {c: {j: math.radians(float(v[:-3])) if isinstance(v, str) else float(v)
                for j, v in vals.items()} for c, vals in raw.items()}


def _within(model: mujoco.MjModel, values: dict[str, float]) -> bool:
    return all(not model.jnt_limited[model.joint(j).id]
               or model.jnt_range[model.joint(j).id][0] <= v <= model.jnt_range[model.joint(j).id][1]
               for j, v in values.items())


@pytest.mark.parametrize("robot", ["go1", "hyq"])
def test_gains_on_a_preset_stands_in_its_first_configuration_within_limits(robot, capsys):
    code, out, err = run_cli(["gains", robot, "-f", "json"], capsys)
    assert code == 0 and "outside its range" not in err, err
    rec = json.loads(out)
    m = S.load(robot).model
    configs = _configs(robot)
    name = next(c for c, vals in configs.items() if _within(m, vals))
    assert name == ("sideways" if robot == "go1" else "C")  # hyq's A and B: past the HAA limit
    assert rec["stance_pose"]["config"] == name
    for j, v in configs[name].items():
        assert rec["q"][j] == pytest.approx(v, abs=1e-12)
    # the torso height: the base origin above the first supporting foot, at the record's q
    d = mujoco.MjData(m)
    for j in range(m.njnt):
        a, n = int(m.jnt_qposadr[j]), 7 if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE else 1
        d.qpos[a:a + n] = np.atleast_1d(rec["q"][m.joint(j).name])
    mujoco.mj_kinematics(m, d)
    root = m.body(m.jnt_bodyid[0]).id
    foot = m.body({"go1": "FR_foot", "hyq": "rf_foot"}[robot]).id  # the preset's first foot
    assert rec["stance_pose"]["height"] == pytest.approx(d.xpos[root][2] - d.xpos[foot][2],
                                                         abs=1e-9)
    assert rec["stance_pose"]["height"] > 0.1
    code, out, _ = run_cli(["gains", robot], capsys)
    assert code == 0 and f"stance: config '{name}', torso height " in out


def test_gains_with_a_raised_leg_joint_given_says_so(capsys):
    code, out, err = run_cli(["gains", "go1", "-q", "FL_calf_joint=-1.2", "-f", "json"], capsys)
    rec = json.loads(out)
    assert code == 0 and rec["stance_pose"]["config"] is None
    assert rec["q"]["FL_calf_joint"] == -1.2
    assert rec["q"]["RR_calf_joint"] == pytest.approx(_configs("go1")["sideways"]["RR_calf_joint"])
    code, out, _ = run_cli(["gains", "go1", "-q", "FL_calf_joint=-1.2"], capsys)
    assert "stance: the joints given, torso height" in out


def test_verify_at_a_height_stands_in_the_default_configuration(capsys):
    code, out, _ = run_cli(["verify", "go1", "--height", "0.28", "-f", "json"], capsys)
    rec = json.loads(out)
    assert code == 0 and rec["stance_pose"]["config"] == "sideways"
    assert rec["stance_pose"]["height"] == pytest.approx(0.28, abs=1e-9)  # as asked
    code, out, _ = run_cli(["verify", "go1", "--height", "0.28", "--config", "down", "-f",
                            "json"], capsys)
    assert code == 0 and json.loads(out)["stance_pose"]["config"] == "down"
    code, out, _ = run_cli(["verify", "go1", "--height", "0.28"], capsys)
    assert code == 0 and "stance: config 'sideways', torso height 0.28 m" in out


def _error(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.startswith("velgain: error:")]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


@pytest.mark.parametrize("support, expect", [
    ("FR_foot,XX_foot", "--support FR_foot,XX_foot: unknown body or site 'XX_foot'; did you mean"),
    ("FR_foot,FR_foot", "--support FR_foot,FR_foot: the two supporting feet are the same point"),
])
def test_a_bad_support_option_is_blamed_on_the_option(support, expect, capsys):
    for model in ("go1", str(S.load("go1").loaded.path)):  # the preset; the URDF without a spec
        code, _, err = run_cli(["stance", model, "--support", support], capsys)
        line = _error(err)
        assert code == 2 and expect in line and "contact.support" not in line, line
