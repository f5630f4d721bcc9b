"""The static description of one level: a height map and the objects on it (no behaviour here).

Lists rather than numpy arrays, because the physics reads single elements every frame and Python
lists index several times faster than numpy for scalars.
"""

from __future__ import annotations

from dataclasses import dataclass

#: Ground height of a column without ground (a pit), and spike top of a column without spikes.
PIT = 10_000
SCREEN_HEIGHT = 224
SCREEN_WIDTH = 320


@dataclass
class Layout:
    """One level's geometry in screen pixels (x grows right, y grows down, the level is 224 high)."""

    width: int  # level width in pixels
    ground: list[int]  # per column: y of the ground surface, PIT where there is none
    slope: list[float]  # per column: sine of the ground's slope (> 0 falls to the right)
    spike_top: list[int]  # per column: y of the spikes' tips, PIT where there are none
    ring_x: list[int]  # ring centres, sorted by x
    ring_y: list[int]
    enemy_left: list[int]  # enemies' patrol paths (centre x), sorted by the left end
    enemy_right: list[int]
    enemy_y: list[int]  # ground under each enemy's path (its feet)
    enemy_speed: list[float]  # px/frame
    enemy_phase: list[float]  # px along the round trip at frame 0
    start_x: int
    goal_x: int  # reaching this x completes the level (the contest's level end)
    water_y: int  # water line; PIT where the level has no water
    max_patrol_px: int  # longest patrol path (bounds the enemy search window)
