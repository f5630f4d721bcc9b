"""sonic-rgc: a harness for level generalization in RL on Sonic (and a synthetic stand-in).

Layers (arrows point one way): ``scripts -> sonic_rgc.cli -> train/evaluate/results ->
{envs, curricula, rainbow}``. ``rainbow`` imports nothing from the rest of the project,
``sonic_rgc.curricula`` only its errors and seeding (``sonic_rgc.errors``, ``sonic_rgc.seeding``),
and ``sonic_rgc.envs`` never imports torch.
"""

from sonic_rgc.errors import SonicRgcError

__all__ = ["SonicRgcError"]
__version__ = "0.1.0"
