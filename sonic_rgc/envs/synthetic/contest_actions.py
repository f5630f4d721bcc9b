"""The contest's seven agent actions (SonicDiscretizer) as physics bits and as Genesis button arrays.

Used by the solver and the calibration, which play at the agent's level (4 frames per action) without
the wrapper stack; the env factory's own discretizer is the one training uses.
"""

from __future__ import annotations

import numpy as np

from sonic_rgc.envs.synthetic.env import BUTTONS, buttons_to_bits
from sonic_rgc.envs.wrappers import SONIC_ACTIONS

#: [LEFT], [RIGHT], [LEFT, DOWN], [RIGHT, DOWN], [DOWN], [DOWN, B], [B]: SonicDiscretizer's combinations.
ACTION_BUTTONS: tuple[tuple[str, ...], ...] = SONIC_ACTIONS
LEFT, RIGHT, LEFT_DOWN, RIGHT_DOWN, DOWN, DOWN_B, B = range(len(ACTION_BUTTONS))
FRAME_SKIP = 4  # frames per agent step (the contest's frame skip)


def _array(names: tuple[str, ...]) -> np.ndarray:
    a = np.zeros(len(BUTTONS), np.int8)
    for name in names:
        a[BUTTONS.index(name)] = 1
    return a


#: Each action as a 12-button array for ``SyntheticSonicEnv.step``.
ACTION_ARRAYS: tuple[np.ndarray, ...] = tuple(_array(names) for names in ACTION_BUTTONS)
#: Each action as the physics' input bits.
ACTION_BITS: tuple[int, ...] = tuple(buttons_to_bits(a) for a in ACTION_ARRAYS)
