"""A search-based controller that proves a level completable and sets the calibration's ceiling.

Best-first search over short macros of contest actions (2 agent steps of 4 frames each), run on the
physics state alone (no rendering; states are cloned). Branches where Sonic is hurt or dies are cut,
and states are deduplicated on a coarse key. The result is an open-loop plan of agent actions that
reaches the goal when replayed without sticky actions.
"""

from __future__ import annotations

import heapq
import itertools
from dataclasses import dataclass

from sonic_rgc.envs.synthetic import physics
from sonic_rgc.envs.synthetic.contest_actions import (
    ACTION_BITS,
    DOWN,
    DOWN_B,
    FRAME_SKIP,
    LEFT,
    RIGHT,
    RIGHT_DOWN,
    B,
)
from sonic_rgc.envs.synthetic.layout import Layout
from sonic_rgc.errors import SonicRgcError

#: The macros the search branches over (agent actions, 4 frames each).
MACROS: tuple[tuple[int, ...], ...] = (
    (RIGHT, RIGHT),
    (B, B),
    (B, RIGHT),
    (RIGHT, B),
    (B, LEFT),
    (LEFT, LEFT),
    (RIGHT_DOWN, RIGHT_DOWN),
    (DOWN_B, DOWN),
)
MAX_AGENT_STEPS = 4500  # the contest's time limit
SPEED_HEURISTIC_PX_PER_FRAME = 2.0  # distance to go is valued as frames at this speed (greedy A*)


class SolverError(SonicRgcError):
    """The search found no way to the goal within its budget (a generator bug if it ever happens)."""


@dataclass(frozen=True)
class Plan:
    """A solution: agent actions (indices of the contest's seven) and what replaying them gives."""

    actions: list[int]
    frames: int  # frames to the goal
    expansions: int  # search nodes expanded (a measure of how hard the level was to search)


def _priority(st: physics.PlayerState, goal_x: int) -> float:
    return st.frame + (goal_x - st.x) / SPEED_HEURISTIC_PX_PER_FRAME


def solve(layout: Layout, max_expansions: int = 200_000) -> Plan:
    """Find a plan that reaches ``layout``'s goal without being hurt; SolverError if none is found."""
    root = physics.new_player(layout)
    counter = itertools.count()
    heap: list[tuple[float, int, physics.PlayerState, tuple | None]] = [
        (_priority(root, layout.goal_x), next(counter), root, None)
    ]
    seen = {root.key()}
    step = physics.step
    expansions = 0
    while heap and expansions < max_expansions:
        _, _, state, trail = heapq.heappop(heap)
        expansions += 1
        for macro in MACROS:
            st = state.clone()
            alive = True
            for action in macro:
                bits = ACTION_BITS[action]
                for _ in range(FRAME_SKIP):
                    step(layout, st, bits)
                if st.dead or st.invulnerable:
                    alive = False
                    break
                if st.won:
                    break
            if not alive or st.frame > MAX_AGENT_STEPS * FRAME_SKIP:
                continue
            node = (trail, macro)
            if st.won:
                return Plan(_unroll(node, st.frame), st.frame, expansions)
            key = st.key()
            if key in seen:
                continue
            seen.add(key)
            heapq.heappush(heap, (_priority(st, layout.goal_x), next(counter), st, node))
    raise SolverError(
        f"no path to the goal (x={layout.goal_x}) after {expansions} expansions; the generator's knobs "
        "allow an obstacle Sonic cannot pass"
    )


def _unroll(node: tuple | None, frames: int) -> list[int]:
    macros = []
    while node is not None:
        node, macro = node
        macros.append(macro)
    actions = [a for macro in reversed(macros) for a in macro]
    return actions[: -(-frames // FRAME_SKIP)]
