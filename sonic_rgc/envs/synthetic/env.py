"""``SyntheticSonicEnv``: a drop-in for a raw stable-retro Sonic env (contest scenario), no ROM needed.

Same spaces and conventions as ``stable_retro.make(game, state, scenario="contest")``: MultiBinary(12)
Genesis buttons, (224, 320, 3) uint8 RGB frames, one ``step`` per 60 Hz frame, ``load_state`` to
switch level, the integration's ``info`` keys, and the contest reward and done rule computed inside
(those of the ``contest`` scenario's ``script.lua``, which ships with stable-retro's Sonic
integrations). The contest wrappers (discretizer, frame skip, time limit...) go on top.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np

from sonic_rgc.envs.synthetic import physics
from sonic_rgc.envs.synthetic.difficulty import difficulty_knobs
from sonic_rgc.envs.synthetic.generator import generate_layout
from sonic_rgc.envs.synthetic.layout import SCREEN_HEIGHT, SCREEN_WIDTH, Layout
from sonic_rgc.envs.synthetic.level_spec import LevelSpec, resolve_level
from sonic_rgc.envs.synthetic.render import Renderer, camera_x, render_static
from sonic_rgc.errors import ConfigError
from sonic_rgc.levels import ACT_PROGRESS_REWARD

#: Genesis buttons in stable-retro's order.
BUTTONS = ["B", "A", "MODE", "START", "UP", "DOWN", "LEFT", "RIGHT", "C", "Y", "X", "Z"]
_JUMP_BUTTONS = (0, 1, 8)  # B, A and C all jump, as in the games
_DOWN, _LEFT, _RIGHT = 5, 6, 7

#: The contest's time bonus (``script.lua`` of the Sonic integrations: up to 1,000 for finishing
#: before 18,000 frames, on top of ``ACT_PROGRESS_REWARD`` for the whole level's progress).
TIME_BONUS_REWARD = 1000.0
TIME_BONUS_FRAMES = 18000


@dataclass(frozen=True)
class LoadedLevel:
    """A generated level and its static image (shared read-only by the envs of a process)."""

    name: LevelSpec
    layout: Layout
    image: np.ndarray  # (224, width, 3): the level with every ring, without Sonic and enemies
    ring_patches: list[np.ndarray]  # the image under each ring without it


#: Levels kept per process: enough for the largest split's training set (about 6 MB each).
LEVEL_CACHE_SIZE = 20


@lru_cache(maxsize=LEVEL_CACHE_SIZE)
def load_level(game: str, state: str, difficulty: str = "full") -> LoadedLevel:
    """Generate (once per process) the level ``state`` of ``game`` at ``difficulty`` (difficulty.py);
    LevelError for unknown names."""
    name = resolve_level(game, state)
    layout = generate_layout(difficulty_knobs(name.zone_spec.knobs, difficulty), name.seed)
    image, patches = render_static(layout, name.zone_spec.theme)
    image.flags.writeable = False
    for patch in patches:
        patch.flags.writeable = False
    return LoadedLevel(name, layout, image, patches)


def buttons_to_bits(action: Any) -> int:
    """The physics' input bits (JUMP, DOWN, LEFT, RIGHT) for a 12-button Genesis action."""
    bits = 0
    if action[0] or action[1] or action[8]:
        bits |= physics.JUMP
    if action[_DOWN]:
        bits |= physics.DOWN
    if action[_LEFT]:
        bits |= physics.LEFT
    if action[_RIGHT]:
        bits |= physics.RIGHT
    return bits


class ContestReward:
    """The contest scenario's reward and done rule, evaluated each frame from Sonic's x."""

    def __init__(self, start_x: float, goal_x: float) -> None:
        self.x0 = start_x
        self.end_x = goal_x - start_x
        self.progress = 0.0

    def update(self, x: float, frame: int) -> tuple[float, bool]:
        """Reward of the frame that brought Sonic to ``x`` (``frame`` frames after reset); done flag."""
        progress = min(max(x - self.x0, 0.0), self.end_x) / self.end_x
        reward = (progress - self.progress) * ACT_PROGRESS_REWARD
        self.progress = progress
        if progress >= 1.0:
            reward += (1.0 - min(max(frame / TIME_BONUS_FRAMES, 0.0), 1.0)) * TIME_BONUS_REWARD
            return reward, True
        return reward, False


class SyntheticSonicEnv(gym.Env):
    """A procedurally generated Sonic-like level for any (game, state) of the Sonic integrations."""

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 60}

    def __init__(
        self, game: str, state: str, render_mode: str | None = None, difficulty: str = "full"
    ) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ConfigError(f"render_mode={render_mode!r}: the synthetic env supports None or 'rgb_array'")
        self.render_mode = render_mode
        self.buttons = list(BUTTONS)
        self.action_space = gym.spaces.MultiBinary(len(BUTTONS))
        self.observation_space = gym.spaces.Box(0, 255, (SCREEN_HEIGHT, SCREEN_WIDTH, 3), np.uint8)
        self._game = game
        self._difficulty = difficulty
        self._level = load_level(game, state, difficulty)
        self._next_state: str | None = None
        self._start()

    @property
    def level(self) -> LoadedLevel:
        """The level being played."""
        return self._level

    @property
    def player(self) -> physics.PlayerState:
        """Sonic's physics state (read it; the solver and tests inspect it)."""
        return self._player

    def load_state(self, state_name: str, inttype: object = None) -> None:
        """Play ``state_name`` of the same game from the next reset (LevelError if unknown)."""
        load_level(self._game, state_name, self._difficulty)
        self._next_state = state_name

    def _start(self) -> None:
        layout = self._level.layout
        if getattr(self, "_renderer_level", None) is not self._level:
            self._renderer = Renderer(
                layout, self._level.name.zone_spec.theme, self._level.image, self._level.ring_patches
            )
            self._renderer_level = self._level
        else:
            self._renderer.reset()
        self._player = physics.new_player(layout)
        self._reward = ContestReward(self._player.x, layout.goal_x)
        self._frame = self._renderer.frame(self._player)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        if self._next_state is not None:
            self._level = load_level(self._game, self._next_state, self._difficulty)
            self._next_state = None
        self._start()
        return self._frame.copy(), self._info()

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        st = self._player
        was_over = st.dead or st.won
        physics.step(self._level.layout, st, buttons_to_bits(action))
        reward, done = (0.0, True) if was_over else self._reward.update(st.x, st.frame)
        self._frame = self._renderer.frame(st)
        obs = self._frame if self.render_mode is None else self._frame.copy()
        return obs, reward, done or st.dead, False, self._info()

    def render(self) -> np.ndarray | None:
        return self._frame.copy() if self.render_mode == "rgb_array" else None

    def _info(self) -> dict[str, Any]:
        st, layout, name = self._player, self._level.layout, self._level.name
        return {
            "x": int(st.x),
            "y": int(st.y),
            "screen_x": camera_x(layout, st.x),
            "screen_x_end": layout.goal_x,
            "lives": st.lives,
            "rings": st.rings,
            "score": st.score,
            "zone": name.zone_spec.zone_id,
            "act": name.act - 1,
            "level_end_bonus": st.level_end_bonus,
        }
