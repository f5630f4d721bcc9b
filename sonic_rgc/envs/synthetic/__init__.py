"""The synthetic backend: a procedurally generated Sonic-like platformer standing in for the ROMs.

``SyntheticSonicEnv(game, state)`` behaves like a raw stable-retro Sonic env with the contest scenario;
``zones.ZONES`` holds every zone's theme and generator knobs; ``solver.solve`` proves levels completable.
"""

from sonic_rgc.envs.synthetic.env import BUTTONS, SyntheticSonicEnv, load_level

__all__ = ["BUTTONS", "SyntheticSonicEnv", "load_level"]
