"""Registers the scripted compound controllers with `hpc-drake diagram` (hpc_drake.diagrams).

Drawn at full depth: for pick_and_place_controller that opens the level-2 controllers
(sievers, primitives, meta-policy, composer, squash) inside the level-3 one.
"""

from hpc_drake.diagrams import register
from hpc_drake.systems.compound import controller_diagrams

for _name, _build in controller_diagrams().items():
    register(_name, max_depth=None)(_build)
