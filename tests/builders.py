"""Shared builders of the test suite: tiny models written inline, problems built from text, and
every helper more than one test file uses. Test files import from here (``from builders import
...``; pyproject puts tests/ on pytest's path); conftest.py holds only fixtures and the session's
environment. No test file imports another."""

from __future__ import annotations

import contextlib
import importlib.metadata
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import mujoco
import numpy as np

import velgain_cli as vg
from velgain_cli.bind import bind
from velgain_cli.cli import app, main
from velgain_cli.evaluate import evaluate
from velgain_cli.model import joint_kind, load_model
from velgain_cli.spec import parse_spec

ROOT = Path(__file__).resolve().parent.parent
MODELS = ROOT / "models"


def problem_from(xml: str, spec_yaml: str, tmp_path: Path, name: str = "m"):
    """A bound problem from MJCF text and spec text."""
    p = tmp_path / f"{name}.xml"
    p.write_text(xml)
    return bind(load_model(p), parse_spec(spec_yaml))


def gains_at(problem, qpos, method="jacobian"):
    return evaluate(problem, np.atleast_2d(qpos), method=method)


def two_r_xml(m1, r1, c1x, c1y, m2, r2, c2, l, extra1: str = "", extra2: str = "") -> str:
    """The planar 2R balancer of IJRR Fig. 4 in MuJoCo's x-z plane (hinges about -y).

    Link coordinates (u along the link, v perpendicular counter-clockwise) map to the body frame
    at q = 0 as x = -v, z = u.
    """
    i1, i2 = m1 * r1 * r1, m2 * r2 * r2
    return f"""<mujoco><compiler angle="radian" inertiafromgeom="false"/><worldbody>
<body name="link1"><joint name="q1" axis="0 -1 0"/>
<inertial pos="{-c1y!r} 0 {c1x!r}" mass="{m1!r}" diaginertia="{i1!r} {i1!r} {i1!r}"/>{extra1}
<body name="link2" pos="0 0 {l!r}"><joint name="q2" axis="0 -1 0"/>
<inertial pos="0 0 {c2!r}" mass="{m2!r}" diaginertia="{i2!r} {i2!r} {i2!r}"/>{extra2}
</body></body></worldbody></mujoco>"""


SPEC_2R = "contact: {type: point, joint: q1}\nactuated: [q2]\n"


def named_chain(*names: str, up: float = 1.0) -> str:
    """A planar chain (hinges about -y) on a contact joint 'foot', then one link per joint of
    ``names`` (odd names on purpose); ``up`` -1 hangs it below the contact."""
    def link(k: int, name: str, com: str, mass: str) -> str:
        return (f'<body name="l{k}" pos="0 0 {0.5 * up!r}"><joint name="{name}" axis="0 -1 0"/>'
                f'<inertial pos="{com}" mass="{mass}" diaginertia="0.01 0.01 0.01"/>')

    body = (f'<body name="l1"><joint name="foot" axis="0 -1 0"/><inertial pos="0 0 {0.3 * up!r}" '
            'mass="1" diaginertia="0.01 0.01 0.01"/>')
    body += "".join(link(k + 2, n, f"0.1 0 {0.3 * up!r}" if k == 0 else f"0 0 {0.2 * up!r}",
                         "1" if k == 0 else "0.5") for k, n in enumerate(names))
    return ('<mujoco><compiler angle="radian" inertiafromgeom="false"/><worldbody>' + body
            + "</body>" * (len(names) + 1) + "</worldbody></mujoco>")


#: a double pendulum on a point whose hip is limited to ±1 rad (a new user's trial model)
DPL_XML = """<mujoco model="dpl"><compiler angle="radian"/><worldbody>
 <body name="link1"><joint name="ankle" type="hinge" axis="0 1 0"/>
  <inertial pos="0 0 0.5" mass="1" diaginertia="0.1 0.1 0.01"/>
  <body name="link2" pos="0 0 1"><joint name="hip" type="hinge" axis="0 1 0" range="-1 1"/>
   <inertial pos="0 0 0.5" mass="2" diaginertia="0.2 0.2 0.01"/></body></body></worldbody></mujoco>"""


def rot2(a: float) -> np.ndarray:
    return np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])


# ---- configurations ------------------------------------------------------------------------------


def random_configurations(p, n: int, seed: int = 0, spread: float = 0.6) -> np.ndarray:
    """n configurations: hinges and slides perturbed, balls and free joints randomly turned."""
    m, rng = p.model, np.random.default_rng(seed)
    q = np.tile(m.qpos0, (n, 1))
    for j in range(m.njnt):
        a, t = int(m.jnt_qposadr[j]), int(m.jnt_type[j])
        if t in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)):
            q[:, a] += rng.uniform(-spread, spread, n)
        else:
            a4 = a + (3 if t == int(mujoco.mjtJoint.mjJNT_FREE) else 0)
            w = np.column_stack([np.ones(n), rng.uniform(-spread / 2, spread / 2, (n, 3))])
            q[:, a4:a4 + 4] = w / np.linalg.norm(w, axis=1, keepdims=True)
    return q


# ---- models in the style of dm_control / gymnasium (planar floating bases) -----------------------


def hopper_xml(leg_axis: str = "0 1 0", root_axis: str = "0 1 0", order=("rootx", "rootz", "rooty")) -> str:
    """A hopper-like planar robot (two slides and a hinge at the root, in ``order``), a toe site."""
    root = {"rootx": '<joint name="rootx" type="slide" axis="1 0 0"/>',
            "rootz": '<joint name="rootz" type="slide" axis="0 0 1"/>',
            "rooty": f'<joint name="rooty" type="hinge" axis="{root_axis}"/>'}
    return f"""
<mujoco model="hopperlike">
  <worldbody>
    <geom name="floor" type="plane" size="5 5 .1"/>
    <body name="torso" pos="0 0 1.25">
      {''.join(root[j] for j in order)}
      <geom name="torso" type="capsule" fromto="0 0 0.2 0 0 -0.2" size=".05"/>
      <body name="thigh" pos="0 0 -0.2">
        <joint name="thigh_joint" type="hinge" axis="0 1 0"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.45" size=".05"/>
        <body name="leg" pos="0 0 -0.45">
          <joint name="leg_joint" type="hinge" axis="{leg_axis}"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.5" size=".04"/>
          <body name="foot" pos="0 0 -0.55">
            <joint name="foot_joint" type="hinge" axis="0 1 0"/>
            <geom type="capsule" fromto="-0.13 0 0 0.26 0 0" size=".06"/>
            <site name="touch_toe" pos="0.26 0 0"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>"""


HOP_Q = {"rooty": 0.15, "thigh_joint": -0.4, "leg_joint": 0.6, "foot_joint": -0.2}


# ---- legs on a free base: a Talos-like leg on its heel-toe line, the 3-D sole's leg --------------


TALOS_HEEL, TALOS_TOE = [-0.05, 0, -0.1], [0.15, 0, -0.1]

TALOS_LEG = """<mujoco model="leg"><compiler angle="radian"/><worldbody>
<body name="pelvis" pos="0 0 0.9"><freejoint name="root"/>
 <inertial pos="0.02 0.06 0.1" mass="10" diaginertia="0.1 0.08 0.06"/>
 <body name="thigh"><joint name="hip" axis="0 1 0"/>
  <inertial pos="0 0.01 -0.2" mass="4" diaginertia="0.05 0.05 0.01"/>
  <body name="shank" pos="0 0 -0.4"><joint name="knee" axis="0 1 0"/>
   <inertial pos="0.01 0 -0.2" mass="3" diaginertia="0.04 0.04 0.01"/>
   <body name="foot" pos="0 0 -0.4"><joint name="ankle" axis="0 1 0"/>
    <inertial pos="0.04 0 -0.05" mass="1" diaginertia="0.003 0.004 0.005"/>
   </body></body></body></body></worldbody></mujoco>"""


def sole_leg_xml(foot_quat: str, ankle_axis: str = "0 1 0") -> str:
    """A leg for the 3-D sole: free base, pitch joints (world y); symmetric about the x-z plane."""
    return f"""<mujoco model="leg"><worldbody>
<body name="pelvis" pos="0 0 0.9"><freejoint name="root"/>
 <inertial pos="0.03 0 0.1" mass="10" diaginertia="0.1 0.08 0.06"/>
 <body name="thigh"><joint name="hip" axis="0 1 0"/>
  <inertial pos="0.01 0 -0.2" mass="4" diaginertia="0.05 0.05 0.01"/>
  <body name="shank" pos="0 0 -0.4"><joint name="knee" axis="0 1 0"/>
   <inertial pos="-0.01 0 -0.2" mass="3" diaginertia="0.04 0.04 0.01"/>
   <body name="foot" pos="0 0 -0.4" quat="{foot_quat}"><joint name="ankle" axis="{ankle_axis}"/>
    <inertial pos="0 0 -0.05" mass="1" diaginertia="0.004 0.004 0.005"/>
   </body></body></body></body></worldbody></mujoco>"""


# ---- a quadruped on a free base (two diagonal feet, stance) --------------------------------------


QUAD_XML = """<mujoco model="quad"><compiler angle="radian"/><worldbody>
<body name="base" pos="0 0 0.4"><freejoint name="root"/>
 <inertial pos="0.01 0.005 0.02" mass="8" diaginertia="0.08 0.2 0.25"/>{legs}
</body></worldbody></mujoco>"""


def quad_leg_xml(name: str, x: float, y: float, extra: str = "") -> str:
    return f"""
 <body name="{name}_hip" pos="{x} {y} 0"><joint name="{name}_haa" axis="1 0 0"/>
  <inertial pos="0 {0.02 if y > 0 else -0.02} 0" mass="0.6" diaginertia="0.002 0.002 0.002"/>
  <body name="{name}_thigh" pos="0 {0.05 if y > 0 else -0.05} 0"><joint name="{name}_hfe" axis="0 1 0"/>
   <inertial pos="0 0 -0.1" mass="0.9" diaginertia="0.006 0.006 0.001"/>
   <body name="{name}_shank" pos="0 0 -0.2"><joint name="{name}_kfe" axis="0 1 0"/>
    <inertial pos="0.005 0 -0.1" mass="0.3" diaginertia="0.003 0.003 0.0005"/>{extra}
    <body name="{name}_foot" pos="0 0 -0.2"><inertial pos="0 0 0" mass="0.05" diaginertia="1e-5 1e-5 1e-5"/>
    </body></body></body></body>"""


def quad_problem(tmp_path, spec: str, fourth_joint: bool = False):
    ankle = '<joint name="{}_ank" axis="0 1 0" pos="0 0 -0.1"/>'
    legs = "".join(quad_leg_xml(nm, x, y, ankle.format(nm) if fourth_joint and nm == "fl" else "")
                   for nm, x, y in (("fl", 0.2, 0.1), ("fr", 0.2, -0.1), ("hl", -0.2, 0.1),
                                    ("hr", -0.2, -0.1)))
    (tmp_path / "quad.xml").write_text(QUAD_XML.format(legs=legs))
    return bind(load_model(tmp_path / "quad.xml"), parse_spec(spec))


# ---- tendons and armature on free, ball, hinge and slide joints ----------------------------------


ARMATURE_XML = """<mujoco><compiler angle="radian"/><worldbody><site name="anchor" pos="0.3 0.2 1.5"/>
<body name="base" pos="0 0 1"><joint name="root" type="free" armature="0.3"/>
  <inertial pos="0 0 0" mass="2" diaginertia="0.1 0.12 0.14"/><site name="s0" pos="0 0.05 0.1"/>
  <body name="l1"><joint name="b1" type="ball" armature="0.02"/>
    <inertial pos="0.1 0 0.1" mass="1" diaginertia="0.01 0.02 0.015"/>
    <body name="l2" pos="0.2 0 0.2"><joint name="h1" axis="0 1 0" armature="0.05"/>
      <inertial pos="0.1 0 0" mass="1" diaginertia="0.01 0.01 0.01"/><site name="s1" pos="0.2 0 0"/>
      <body name="l3" pos="0.2 0 0"><joint name="h2" axis="0 1 0"/>
        <joint name="s2" type="slide" axis="1 0 0" armature="0.4"/>
        <inertial pos="0.1 0 0" mass="0.5" diaginertia="0.01 0.01 0.01"/><site name="s3" pos="0.2 0 0.05"/>
      </body></body></body></body></worldbody>
<tendon>
  <fixed name="tf" armature="0.2"><joint joint="h1" coef="1"/><joint joint="h2" coef="-0.5"/></fixed>
  <spatial name="ts" armature="0.1"><site site="s0"/><site site="s1"/><site site="s3"/></spatial>
  <spatial name="tw" armature="0.07"><site site="anchor"/><site site="s3"/></spatial>
  <fixed name="plain"><joint joint="s2" coef="1"/></fixed>
</tendon></mujoco>"""


# ---- example-robot-data --------------------------------------------------------------------------


def erd_urdf(name: str) -> Path:
    """The installed file of an example-robot-data URDF by its file name (in a robot's
    ``urdf/`` folder, or ``robots/`` as Talos's)."""
    dist = importlib.metadata.distribution("example-robot-data")
    for f in dist.files or []:
        if str(f).endswith((f"/urdf/{name}", f"_data/robots/{name}")):
            return Path(str(dist.locate_file(f)))
    raise FileNotFoundError(name)


def run_cli(argv: list[str], capsys) -> tuple[int, str, str]:
    """``velgain ARGV`` in this process: exit code, stdout, stderr (pytest's capsys)."""
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def no_temporaries(d: Path) -> None:
    """No temporaries (``*.part*``) of an output transaction left anywhere under ``d``."""
    left = [p.name for p in d.rglob("*") if ".part" in p.name]
    assert not left, left


def one_line(stderr: bytes, *expect: str) -> str:
    """The one line a refused run writes on stderr (no traceback), holding each of ``expect``."""
    text = stderr.decode()
    assert "Traceback" not in text, text
    lines = [ln for ln in text.splitlines() if ln.strip()]
    assert len(lines) == 1, text
    for e in expect:
        assert e in lines[0], lines[0]
    return lines[0]


#: a small optimisation of the triple pendulum's two masses (the fault tests' design spec)
OPT_SPEC = f"""schema: 1
model: {MODELS / "triple_pendulum_initial.xml"}
contact: {{type: point, joint: q1}}
actuated: [q2, q3]
parameters:
  m2: {{body: link2, field: mass, bounds: [0.1, 1.2]}}
  m3: {{body: link3, field: mass, bounds: [0.1, 1.2]}}
optimize:
  joints: [q2, q3]
  regions:
    - {{over: {{q2: "0:3:5", q3: "-3:3:5"}}}}
  maxiter: 15
"""


# ---- every command of the CLI on every shipped model ---------------------------------------------


def input_axes(name):
    p = vg.load(name)
    m = p.model
    out = [j for j in p.input_joints() if joint_kind(m, m.joint(j).id) in ("hinge", "slide")]
    return out


def invocations(cmd: str, model: str) -> list[list[str]]:
    joints = input_axes(model)
    a, b = (joints + joints)[:2] if joints else ("q", "q")
    return {
        "gains": [["gains", model], ["gains", model, "-f", "json"], ["gains", model, "-f", "csv"]],
        "map": [["map", model, "--x", f"{a}=0:0.5:4", "--y", f"{b}=-0.2:0.3:3"]],
        "sweep": [["sweep", model, "--param", f"{a}=0:0.5:5"]],
        "check": [["check", model]],
        "verify": [["verify", model]],
        "optimize": [["optimize", model]],
        "models": [["models"]],
        "hyq": [["hyq", "--config", "C", "--height", "0.6:0.6:1"]],
        "balance": [["balance", model, "--joint", vg.load(model).actuated_names[0], "--to", "0.1",
                     "--duration", "0.5"]],
        "controller": [["controller", model, "--joint", vg.load(model).actuated_names[0]]],
        # the model loaded and evaluated, then a port no server can take (it never serves)
        "view": [["view", model, "--port", "70000"]],
        "spec": [["spec", str(MODELS / f"{model}.yaml")]] if (MODELS / f"{model}.yaml").is_file()
        else [["spec", "--schema"]],
    }.get(cmd, [[cmd, model]])


COMMANDS = sorted(c.name or c.callback.__name__ for c in app.registered_commands)
SHIPPED = sorted(p.stem for p in MODELS.glob("*.xml"))
#: commands whose run does not depend on the model: once is enough
MODEL_FREE = ("models", "hyq")
COMMAND_CASES = [(c, m) for c in COMMANDS for m in (SHIPPED[:1] if c in MODEL_FREE else SHIPPED)]


DESIGN_SPEC = MODELS / "triple_pendulum_design.yaml"


def small_spec(tmp_path: Path, method: str = "nelder-mead", maxiter: int = 300,
               grid: tuple[int, int] = (4, 5)) -> Path:
    """The shipped triple pendulum design spec with a small optimize grid (fast scores)."""
    text = DESIGN_SPEC.read_text()
    text = text.replace("model: triple_pendulum_initial.xml",
                        f"model: {MODELS / 'triple_pendulum_initial.xml'}")
    text = text.replace('q2: "0:3.1416:13", q3: "-3.1416:3.1416:25"',
                        f'q2: "0:3.1416:{grid[0]}", q3: "-3.1416:3.1416:{grid[1]}"')
    text = text.replace("method: nelder-mead", f"method: {method}")
    text = text.replace("maxiter: 300", f"maxiter: {maxiter}")
    assert f'q3: "-3.1416:3.1416:{grid[1]}"' in text and f"method: {method}" in text
    p = tmp_path / "design.yaml"
    p.write_text(text)
    return p


# ---- Dask -----------------------------------------------------------------------------------


def child_env() -> dict:
    """The environment of a child process that imports velgain from this checkout."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT)] + [x for x in env.get("PYTHONPATH", "")
                                                       .split(os.pathsep) if x])
    return env


@contextlib.contextmanager
def scheduler_and_two_workers(tmp_path: Path, workers: int = 2):
    """``dask scheduler`` and ``workers`` (two) ``dask worker`` processes on 127.0.0.1, one
    thread each (bounded waits); yields the scheduler file and address (the tests and
    benchmarks/bench_study.py)."""
    sf = tmp_path / "scheduler.json"
    dask = [sys.executable, "-m", "dask"]
    procs = []
    log = open(tmp_path / "dask.log", "w")
    try:
        procs.append(subprocess.Popen(
            dask + ["scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                    "--scheduler-file", str(sf), "--idle-timeout", "300"],
            env=child_env(), stdout=log, stderr=log))
        deadline = time.monotonic() + 60
        while not sf.exists() or not sf.read_text().strip():
            assert time.monotonic() < deadline, "the scheduler did not start"
            assert procs[0].poll() is None, "the scheduler exited"
            time.sleep(0.1)
        for i in range(workers):
            procs.append(subprocess.Popen(
                dask + ["worker", "--scheduler-file", str(sf), "--nworkers", "1", "--nthreads",
                        "1", "--no-dashboard", "--death-timeout", "60", "--name", f"w{i}"],
                env=child_env(), stdout=log, stderr=log))
        import distributed

        with distributed.Client(scheduler_file=str(sf), timeout=30) as c:
            c.wait_for_workers(workers, timeout=60)
        yield str(sf), json.loads(sf.read_text())["address"]
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in reversed(procs):
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(timeout=10)
        log.close()


def run_c(tmp_path: Path, source: str) -> str:
    """Compile ``source`` (C99) with the system C compiler, warnings as errors, run it and
    return what it printed (the controller header tests)."""
    import shutil

    assert shutil.which("cc"), "the C header tests need the system C compiler (cc)"
    prog, exe = tmp_path / "main.c", tmp_path / "main"
    prog.write_text(source)
    cc = subprocess.run(["cc", "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic",
                         str(prog), "-o", str(exe)], capture_output=True, text=True)
    assert cc.returncode == 0, cc.stderr
    return subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout


#: an RL-suite hopper standing on its toe (a site), rooted at the torso by two slides and a hinge
HOPPER = """<mujoco model="hopper">
  <compiler angle="radian"/>
  <worldbody>
    <body name="torso" pos="0 0 1">
      <joint name="rootx" type="slide" axis="1 0 0"/>
      <joint name="rootz" type="slide" axis="0 0 1"/>
      <joint name="rooty" type="hinge" axis="0 1 0"/>
      <geom name="torso" type="capsule" fromto="0 0 -.05 0 0 .2" size="0.05" mass="3.5"/>
      <body name="pelvis" pos="0 0 -.05">
        <joint name="waist" type="hinge" axis="0 1 0"/>
        <geom name="pelvis" type="capsule" fromto="0 0 0 0 0 -.15" size="0.065" mass="1.5"/>
        <body name="thigh" pos="0 0 -.2">
          <joint name="hip" type="hinge" axis="0 1 0"/>
          <geom name="thigh" type="capsule" fromto="0 0 0 0 0 -.33" size="0.04" mass="1.2"/>
          <body name="calf" pos="0 0 -.33">
            <joint name="knee" type="hinge" axis="0 1 0"/>
            <geom name="calf" type="capsule" fromto="0 0 0 0 0 -.32" size="0.03" mass="0.8"/>
            <body name="foot" pos="0 0 -.32">
              <joint name="ankle" type="hinge" axis="0 1 0"/>
              <geom name="foot" type="capsule" fromto="-.08 0 0 .17 0 0" size="0.04" mass="0.5"/>
              <site name="toe" pos="0.17 0 0"/>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


# ---- a long planar chain (the memory budget, the benchmark's 200 links) -------------------------


def chain_xml(n: int) -> str:
    """A planar chain of n unit links (hinges about -y), each 1 kg at its middle."""
    body = ""
    for i in range(n):
        pos = "0 0 0" if i == 0 else "0 0 0.1"
        body += (f'<body name="l{i}" pos="{pos}"><joint name="q{i}" axis="0 -1 0"/>'
                 f'<inertial pos="0 0 0.05" mass="1" diaginertia="0.001 0.001 0.001"/>')
    body += "</body>" * n
    return (f'<mujoco><compiler angle="radian" inertiafromgeom="false"/><worldbody>{body}'
            "</worldbody></mujoco>")
