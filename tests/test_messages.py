"""Messages a new user meets: a vertical contact hinge, the default contact on a legged robot,
the undefined-value lines of the gains table and the map/sweep summary."""

from __future__ import annotations

import warnings

import pytest
from conftest import problem_from

from velgain_cli.errors import SpecError
from velgain_cli.model import load_model
from velgain_cli.problem import bind
from velgain_cli.spec import Spec

#: An arm bolted to the world whose first joint turns about the vertical (a UR-style base).
ARM = """<mujoco><compiler angle="radian" inertiafromgeom="false"/><worldbody>
<body name="base"><joint name="pan" axis="0 0 1"/>
 <inertial pos="0 0 0.1" mass="2" diaginertia="0.01 0.01 0.01"/>
 <body name="upper" pos="0 0 0.2"><joint name="lift" axis="0 1 0"/>
  <inertial pos="0.2 0 0" mass="1" diaginertia="0.01 0.01 0.01"/></body>
</body></worldbody></mujoco>"""

#: A trunk welded to the world with a leg whose first joint (abduction, about x) is followed by
#: a hip flexion about y: not planar about the first joint.
LEG = """<mujoco><compiler angle="radian" inertiafromgeom="false"/><worldbody>
<body name="trunk" pos="0 0 0.5"><inertial pos="0 0 0" mass="5" diaginertia="0.1 0.1 0.1"/>
 <body name="hip" pos="0.2 0.1 0"><joint name="haa" axis="1 0 0"/>
  <inertial pos="0 0 0" mass="0.5" diaginertia="0.001 0.001 0.001"/>
  <body name="thigh"><joint name="hfe" axis="0 1 0"/>
   <inertial pos="0 0 -0.1" mass="0.5" diaginertia="0.001 0.001 0.001"/></body>
 </body></body></worldbody></mujoco>"""


def test_vertical_contact_hinge_is_refused_without_a_numpy_warning(tmp_path):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(SpecError, match="vertical"):
            problem_from(ARM, "contact: {type: point, joint: pan}\n", tmp_path)


def test_default_contact_error_says_which_joint_and_what_to_do(tmp_path):
    p = tmp_path / "leg.xml"
    p.write_text(LEG)
    with pytest.raises(SpecError) as e:
        bind(load_model(p), Spec())
    msg = str(e.value)
    assert "default contact is joint 'haa'" in msg and "body 'hip'" in msg
    assert "floating_base: true" in msg and "\n" not in msg
