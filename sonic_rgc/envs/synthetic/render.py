"""Pictures: each level's static image is drawn once; a frame is a 320-wide slice of it plus sprites.

Rings are part of the static image; a collected ring is erased from this env's copy of the image
(and put back at reset), so a frame costs one slice copy and two or three small sprite blits.
"""

from __future__ import annotations

from bisect import bisect_left

import numpy as np

from sonic_rgc.envs.synthetic.layout import PIT, SCREEN_HEIGHT, SCREEN_WIDTH, Layout
from sonic_rgc.envs.synthetic.physics import (
    ENEMY_HALF_WIDTH,
    ENEMY_HEIGHT,
    RING_RADIUS,
    PlayerState,
    enemy_position,
)
from sonic_rgc.envs.synthetic.zones import Theme

H = SCREEN_HEIGHT
RING_COLOR = np.array((250, 210, 40), np.float32)
SPIKE_COLOR = np.array((200, 200, 210), np.float32)
WATER_ALPHA = 0.45


def _color(c: tuple[int, int, int]) -> np.ndarray:
    return np.array(c, np.float32)


def _hash(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """A cheap deterministic integer hash of pixel coordinates (for stars and noise)."""
    return ((x * 73856093) ^ (y * 19349663)) & 0xFFFF


def _background(kind: str, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Boolean masks (shape, shade) of a background pattern over the coordinate grids x, y."""
    xf = x.astype(np.float32)
    if kind == "hills":
        top = 120 + 22 * np.sin(xf / 61) + 14 * np.sin(xf / 23 + 1)
        shape = y > top
        return shape, shape & (((y - top.astype(np.int32)) // 10) % 2 == 0)
    if kind == "mountains":
        top = 60 + np.abs((x // 2) % 160 - 80)
        shape = y > top
        return shape, shape & (y < top + 12)
    if kind == "buildings":
        block = x // 40
        top = H - 90 - (block * 7919) % 90
        shape = (y > top) & (x % 40 < 32)
        return shape, shape & (x % 8 < 4) & (y % 12 < 6)
    if kind == "stars":
        return _hash(x, y) % 353 == 0, _hash(x // 3, y // 3) % 997 == 0
    if kind == "bricks":
        offset = 16 * ((y // 16) % 2)
        shape = np.ones_like(y > 0) & (x > -1)
        return shape, (y % 16 == 0) | ((x + offset) % 32 == 0)
    if kind == "pipes":
        shape = ((y // 24) % 3 == 0) | (x % 96 < 14)
        return shape, shape & ((y % 24 == 3) | (x % 96 == 3))
    if kind == "waves":
        shape = y > 130 + 6 * np.sin(xf / 40)
        return shape, shape & ((y + (4 * np.sin(xf / 16)).astype(np.int32)) % 12 < 2)
    if kind == "checker":
        shape = ((x + y) // 32 + (x - y + 4096) // 32) % 2 == 0
        return shape & (y > 40), (x + y) % 64 == 0
    raise ValueError(f"unknown background kind {kind!r}")


def _texture(kind: str, x: np.ndarray, y: np.ndarray, t: int) -> np.ndarray:
    """Boolean mask of a ground texture's second colour, period ``t`` pixels."""
    if kind == "checker":
        return (x // t + y // t) % 2 == 1
    if kind == "bricks":
        return (y % t == 0) | ((x + (t // 2) * ((y // t) % 2)) % t == 0)
    if kind == "stripes":
        return (y // max(1, t // 2)) % 2 == 1
    if kind == "diagonal":
        return ((x + y) // t) % 2 == 1
    if kind == "dots":
        return ((x % t) - t // 2) ** 2 + ((y % t) - t // 2) ** 2 < (t // 3) ** 2
    if kind == "blocks":
        return (x % t < 2) | (y % t < 2)
    if kind == "noise":
        return _hash(x // 4, y // 4) % 3 == 0
    if kind == "zigzag":
        return ((y + np.abs(x % t - t // 2)) // max(1, t // 2)) % 2 == 1
    raise ValueError(f"unknown texture kind {kind!r}")


def _draw_ring(img: np.ndarray, cx: int, cy: int, color: np.ndarray) -> None:
    r = RING_RADIUS
    y0, x0 = max(cy - r, 0), max(cx - r, 0)
    patch = img[y0 : cy + r, x0 : cx + r]
    yy, xx = np.mgrid[y0 : y0 + patch.shape[0], x0 : x0 + patch.shape[1]]
    d2 = (yy - cy + 0.5) ** 2 + (xx - cx + 0.5) ** 2
    patch[(d2 < (r - 1) ** 2) & (d2 > (r - 4) ** 2)] = color
    patch[(d2 <= (r - 4) ** 2) & (d2 > (r - 5) ** 2)] = color * 0.6


def render_static(layout: Layout, theme: Theme) -> tuple[np.ndarray, list[np.ndarray]]:
    """The whole level as one (224, width, 3) uint8 image without Sonic and enemies, and for each
    ring the image patch under it without the ring (to erase collected rings)."""
    w = layout.width
    x = np.arange(w, dtype=np.int32)[None, :]
    y = np.arange(H, dtype=np.int32)[:, None]
    t = (y / (H - 1)).astype(np.float32)[..., None]
    img = np.broadcast_to(_color(theme.sky_top) * (1 - t) + _color(theme.sky_bottom) * t, (H, w, 3)).copy()
    shape, shade = _background(theme.background, x, y)
    img[shape] = _color(theme.background_color)
    img[shade] = _color(theme.background_shade)
    ground = np.array(layout.ground, np.int32)[None, :]
    depth = y - ground
    solid = depth >= 0
    tex = _texture(theme.texture, x, y, theme.tile_px)
    img[solid & ~tex] = _color(theme.ground_a)
    img[solid & tex] = _color(theme.ground_b)
    img[solid & (depth < 6)] = _color(theme.ground_top)
    img[solid & (depth >= 6) & (depth < 8)] = _color(theme.ground_top) * 0.6
    spike_top = np.array(layout.spike_top, np.int32)[None, :]
    rise = y - spike_top
    spikes = (spike_top < PIT) & (rise >= 0) & (rise < 16) & (rise >= 2 * np.abs(x % 16 - 8))
    img[spikes] = SPIKE_COLOR
    img[spikes & (x % 16 < 8)] = SPIKE_COLOR * 0.7
    gx, gy = layout.goal_x, layout.ground[layout.goal_x]
    img[max(gy - 56, 0) : gy, gx - 2 : gx + 2] = (90, 90, 90)
    img[max(gy - 80, 0) : gy - 56, gx - 12 : gx + 12] = (40, 90, 230)
    img[max(gy - 74, 0) : gy - 62, gx - 6 : gx + 6] = (240, 240, 240)
    if layout.water_y < H:
        under = img[layout.water_y :]
        under *= 1 - WATER_ALPHA
        under += WATER_ALPHA * _color(theme.water_color)
        img[layout.water_y : layout.water_y + 2] = _color(theme.water_color) * 0.5 + 127
    image = np.clip(img, 0, 255).astype(np.uint8)
    patches = [image[ring_box(layout, i)].copy() for i in range(len(layout.ring_x))]
    water = _color(theme.water_color)
    for cx, cy in zip(layout.ring_x, layout.ring_y, strict=True):
        color = RING_COLOR * (1 - WATER_ALPHA) + WATER_ALPHA * water if cy > layout.water_y else RING_COLOR
        _draw_ring(image, cx, cy, color)
    return image, patches


def ring_box(layout: Layout, i: int) -> tuple[slice, slice]:
    """The image region that ring ``i`` covers."""
    cx, cy, r = layout.ring_x[i], layout.ring_y[i], RING_RADIUS
    return slice(max(cy - r, 0), max(cy + r, 0)), slice(cx - r, cx + r)


def _sprite(rows: list[str], palette: dict[str, tuple[int, int, int]]) -> tuple[np.ndarray, np.ndarray]:
    """An (h, w, 3) colour array and (h, w, 1) mask from ASCII art ('.' is transparent)."""
    h, w = len(rows), len(rows[0])
    rgb = np.zeros((h, w, 3), np.uint8)
    mask = np.zeros((h, w, 1), bool)
    for i, row in enumerate(rows):
        for j, ch in enumerate(row):
            if ch != ".":
                rgb[i, j] = palette[ch]
                mask[i, j] = True
    return np.repeat(np.repeat(rgb, 2, 0), 2, 1), np.repeat(np.repeat(mask, 2, 0), 2, 1)


_SONIC_PALETTE = {"b": (20, 60, 220), "d": (10, 30, 130), "s": (250, 200, 150), "w": (255, 255, 255),
                  "r": (220, 30, 30), "k": (0, 0, 0)}  # fmt: skip
_SONIC_STAND = [
    "..dbbbb...",
    ".dbbbbbb..",
    "dbbbbwwk..",
    ".bbbbwwk..",
    "dbbbbsss..",
    ".bbbsss...",
    "..bbbb....",
    ".sbbbbs...",
    "..bbbb....",
    "..sbbs....",
    "..bb.bb...",
    "..bb..b...",
    ".rrr.rrr..",
    "rrrr.rrrr.",
    "..........",
    "..........",
]
_SONIC_BALL = [
    "...dbbd...",
    ".dbbbbbbd.",
    ".bbwbbbbb.",
    "dbbbwbbbbd",
    "bbbbbwbbbb",
    "bbbbbbwbbb",
    "dbbbbbbwbd",
    ".bbbbbbbb.",
    ".dbbbbbbd.",
    "...dbbd...",
    "..........",
]
_ENEMY = [
    "....eeee....",
    "..eeeeeeee..",
    ".eeeeewwkee.",
    "eeeeeewwkeee",
    "eeeeeeeeeeee",
    "eeeeeeeeeeee",
    ".gggggggggg.",
    "..kk....kk..",
    ".kkkk..kkkk.",
    "..kk....kk..",
]


class Sprites:
    """Sonic (standing, curled) and the zone's enemy, facing right and left."""

    def __init__(self, theme: Theme) -> None:
        stand = _sprite(_SONIC_STAND, _SONIC_PALETTE)
        ball = _sprite(_SONIC_BALL, _SONIC_PALETTE)
        enemy = _sprite(_ENEMY, {"e": theme.enemy_color, "w": (255, 255, 255), "k": (0, 0, 0),
                                 "g": (120, 120, 120)})  # fmt: skip
        self.sonic = {(False, 1): stand, (True, 1): ball}
        self.enemy = {1: enemy}
        for table, key, sprite in ((self.sonic, (False, -1), stand), (self.sonic, (True, -1), ball)):
            table[key] = (sprite[0][:, ::-1].copy(), sprite[1][:, ::-1].copy())
        self.enemy[-1] = (enemy[0][:, ::-1].copy(), enemy[1][:, ::-1].copy())


def blit(frame: np.ndarray, sprite: tuple[np.ndarray, np.ndarray], left: int, top: int) -> None:
    """Draw ``sprite`` with its top-left corner at (left, top) of ``frame``, clipped to the frame."""
    rgb, mask = sprite
    h, w = mask.shape[:2]
    x0, y0 = max(left, 0), max(top, 0)
    x1, y1 = min(left + w, SCREEN_WIDTH), min(top + h, H)
    if x0 >= x1 or y0 >= y1:
        return
    sl = (slice(y0 - top, y1 - top), slice(x0 - left, x1 - left))
    np.copyto(frame[y0:y1, x0:x1], rgb[sl], where=mask[sl])


def camera_x(layout: Layout, x: float) -> int:
    """The screen's left edge in level pixels: Sonic centred, clamped to the level."""
    return max(0, min(int(x) - SCREEN_WIDTH // 2, layout.width - SCREEN_WIDTH))


class Renderer:
    """This env's copy of a level image; makes frames from a :class:`PlayerState`."""

    def __init__(
        self, layout: Layout, theme: Theme, image: np.ndarray, ring_patches: list[np.ndarray]
    ) -> None:
        self._layout = layout
        self._image = image  # with every ring (read-only, shared between the envs of a process)
        self._ring_patches = ring_patches  # what lies under each ring (read-only, shared)
        self._canvas = image.copy()  # without the rings collected in this episode
        self._erased = 0  # ring bits erased from the canvas
        self._sprites = Sprites(theme)

    def reset(self) -> None:
        """Put every erased ring back."""
        mask, i = self._erased, 0
        while mask:
            if mask & 1:
                box = ring_box(self._layout, i)
                self._canvas[box] = self._image[box]
            mask >>= 1
            i += 1
        self._erased = 0

    def frame(self, st: PlayerState) -> np.ndarray:
        """A new (224, 320, 3) uint8 array showing ``st`` (never a view of internal buffers)."""
        layout = self._layout
        new = st.ring_mask & ~self._erased
        i = 0
        while new:
            if new & 1:
                self._canvas[ring_box(layout, i)] = self._ring_patches[i]
            new >>= 1
            i += 1
        self._erased = st.ring_mask
        sx = camera_x(layout, st.x)
        out = self._canvas[:, sx : sx + SCREEN_WIDTH].copy()
        el = layout.enemy_left
        for i in range(bisect_left(el, sx - layout.max_patrol_px - ENEMY_HALF_WIDTH), len(el)):
            if el[i] > sx + SCREEN_WIDTH + ENEMY_HALF_WIDTH:
                break
            if layout.enemy_right[i] < sx - ENEMY_HALF_WIDTH or st.enemy_mask >> i & 1:
                continue
            ex, ey, facing = enemy_position(layout, i, st.frame)
            sprite = self._sprites.enemy[facing]
            blit(out, sprite, int(ex) - ENEMY_HALF_WIDTH - sx, ey - ENEMY_HEIGHT)
        if st.dead or not (st.invulnerable // 4) % 2:
            sprite = self._sprites.sonic[(st.ball, st.facing)]
            h, w = sprite[1].shape[:2]
            blit(out, sprite, int(st.x) - w // 2 - sx, int(st.y) - h + (4 if not st.ball else 0))
        return out
