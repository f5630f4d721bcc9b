"""``python -m sonic_rgc.envs.synthetic.pictures DIR``: the level pictures of docs/synthetic.md.

Writes, for a few levels of different zones, the first 960 pixels of the level (three screens) with
Sonic and the enemies as they stand at the start, as ``synthetic_<game>_<state>.png``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import imageio.v3 as iio
import numpy as np

from sonic_rgc.envs.synthetic import physics
from sonic_rgc.envs.synthetic.env import load_level
from sonic_rgc.envs.synthetic.layout import SCREEN_WIDTH
from sonic_rgc.envs.synthetic.render import Renderer
from sonic_rgc.levels import Level, bare_game

DEFAULT_LEVELS = (
    "SonicTheHedgehog-Genesis/GreenHillZone.Act1",
    "SonicTheHedgehog-Genesis/GreenHillZone.Act2",
    "SonicTheHedgehog-Genesis/LabyrinthZone.Act1",
    "SonicTheHedgehog-Genesis/StarLightZone.Act1",
    "SonicTheHedgehog2-Genesis/CasinoNightZone.Act1",
    "SonicTheHedgehog2-Genesis/HillTopZone.Act1",
)
SCREENS = 3


def level_picture(game: str, state: str) -> np.ndarray:
    """Three screens side by side from the start of the level, with Sonic and the enemies."""
    level = load_level(game, state)
    renderer = Renderer(level.layout, level.name.zone_spec.theme, level.image, level.ring_patches)
    screens = []
    for i in range(SCREENS):
        st = physics.new_player(level.layout)
        if i:  # a camera further right; Sonic hidden (the invulnerability blink's off phase)
            st.x = float(i * SCREEN_WIDTH + SCREEN_WIDTH // 2)
            st.invulnerable = 4
        screens.append(renderer.frame(st))
    return np.concatenate(screens, axis=1)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out_dir", type=Path)
    parser.add_argument("--levels", nargs="*", default=list(DEFAULT_LEVELS), help="GAME/STATE levels")
    args = parser.parse_args(argv)
    args.out_dir.mkdir(parents=True, exist_ok=True)
    for text in args.levels:
        level = Level.parse(text)
        game, state = bare_game(level.game).removesuffix("-Genesis").lower(), level.state.lower()
        path = args.out_dir / f"synthetic_{game}_{state.replace('.', '_')}.png"
        iio.imwrite(path, level_picture(level.game, level.state))
        print(path)


if __name__ == "__main__":
    from sonic_rgc.cli import guarded

    guarded(main)
