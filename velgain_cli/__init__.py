"""velgain: Featherstone's balance velocity gains for any robot given as URDF or MJCF.

The library is organised along the data flow of the design document:
model (:mod:`velgain_cli.model`) → spec (:mod:`velgain_cli.spec`) → mapping
(:mod:`velgain_cli.mappings`) → dynamics (:mod:`velgain_cli.dynamics`, the only MuJoCo caller)
→ pure gain math (:mod:`velgain_cli.gains`) → evaluation (:mod:`velgain_cli.evaluate`).
"""

__version__ = "0.1.0"
