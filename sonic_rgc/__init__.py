"""sonic-rgc: a harness for level generalization in RL on Sonic (and a synthetic stand-in).

Layers (arrows point one way): ``scripts -> sonic_rgc.cli -> train/evaluate/results ->
{envs, curricula, rainbow}``. ``rainbow`` and ``sonic_rgc.curricula`` import nothing from the rest
of the project, and ``sonic_rgc.envs`` never imports torch.
"""

from sonic_rgc.errors import SonicRgcError

__all__ = ["SonicRgcError"]
__version__ = "0.1.0"
