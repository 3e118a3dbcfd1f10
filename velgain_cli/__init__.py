"""velgain: Featherstone's balance velocity gains for any robot given as URDF or MJCF.

The library is organised along the data flow of the design document:
model (:mod:`velgain_cli.model`) → spec (:mod:`velgain_cli.spec`) → mapping
(:mod:`velgain_cli.mappings`) → dynamics (:mod:`velgain_cli.dynamics`, the only MuJoCo caller)
→ pure gain math (:mod:`velgain_cli.gains`) → evaluation (:mod:`velgain_cli.evaluate`).
"""

import os as _os

# velgain never renders with MuJoCo: skip loading its OpenGL bindings (~30 ms at start-up).
# An application that sets MUJOCO_GL itself, or imported mujoco first, keeps its choice.
_os.environ.setdefault("MUJOCO_GL", "disable")

__version__ = "0.1.0"
