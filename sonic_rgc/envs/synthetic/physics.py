"""Sonic's movement and the level's hazards, one 60 Hz frame at a time, with no rendering.

The constants follow the Sonic games (pixels per frame): slow acceleration to a top speed of 6,
strong braking, a jump whose height depends on how long the button is held, rolling (DOWN while
moving: no acceleration, little friction, destroys enemies), the spin dash (DOWN+jump from
standstill charges, releasing DOWN launches), slopes that speed Sonic up downhill and slow him
uphill, and water where everything is slower. The level is a height map (one ground height per pixel
column, so walls are steep steps and pits are columns without ground).

Everything here is plain Python on scalars: one frame costs a few microseconds, and a
:class:`PlayerState` is cheap to clone, which the solver's search relies on.
"""

from __future__ import annotations

from bisect import bisect_left, bisect_right
from dataclasses import dataclass

from sonic_rgc.envs.synthetic.layout import PIT, Layout

# Button bits of the physics input (the env maps the 12 Genesis buttons onto these).
JUMP = 1
DOWN = 2
LEFT = 4
RIGHT = 8


@dataclass(frozen=True)
class Medium:
    """Movement constants in one medium, in px/frame (speeds) and px/frame^2 (accelerations)."""

    accel: float  # ground acceleration while holding a direction
    decel: float  # ground braking while holding against the motion
    friction: float  # ground deceleration with no direction held
    top_speed: float  # the speed that holding a direction reaches (slopes and rolling go beyond)
    air_accel: float  # acceleration in the air while holding a direction
    gravity: float
    jump_speed: float  # upward speed at take-off
    jump_release_speed: float  # releasing jump caps the upward speed at this (short hops)


AIR = Medium(0.046875, 0.5, 0.046875, 6.0, 0.09375, 0.21875, 6.5, 4.0)
WATER = Medium(0.0234375, 0.25, 0.0234375, 3.0, 0.046875, 0.0625, 3.5, 2.0)

ROLL_FRICTION = 0.0234375  # rolling deceleration with no input
ROLL_DECEL = 0.125  # rolling deceleration while holding against the motion
ROLL_MIN_SPEED = 1.0  # DOWN rolls at or above this speed, crouches below it
UNROLL_SPEED = 0.5  # a roll slower than this stands Sonic up
MAX_SPEED = 16.0  # absolute speed cap
SLOPE_WALK = 0.125  # slope factor while walking (times the sine of the slope)
SLOPE_ROLL_UP = 0.078125  # slope factor while rolling uphill
SLOPE_ROLL_DOWN = 0.3125  # slope factor while rolling downhill
SPINDASH_BASE_SPEED = 8.0  # launch speed of an uncharged spin dash
SPINDASH_CHARGE_STEP = 2.0  # charge added by each press of jump while crouching
SPINDASH_MAX_CHARGE = 8.0  # a full charge adds MAX/2 = 4 px/frame
MAX_FALL_SPEED = 16.0
WATER_EXIT_BOOST = 2.0  # leaving the water upwards doubles the upward speed (as in the games)
AIR_DRAG_VY = 4.0  # near the top of a jump (|vy| < this, going up) horizontal speed decays by 1/32
HURT_BOUNCE = (2.0, 4.0)  # knock-back speed (backwards, upwards) when hurt with rings
INVULNERABLE_FRAMES = 120  # after being hurt
TIME_OVER_FRAMES = 36000  # ten minutes: the games' time over, which costs a life

HALF_WIDTH = 9  # half the hit box width; walls stop the box's edge
SENSOR_DX = 7  # the two ground sensors sit this far left and right of the centre
STAND_HEIGHT = 30  # hit box height standing or running
BALL_HEIGHT = 22  # hit box height rolling or jumping
STEP_UP_PX = 12  # ground rising more than this in front of Sonic is a wall
STICK_DOWN_PX = 16  # on the ground, Sonic follows a surface falling by at most this (+ his speed)
SUBSTEP_PX = 8.0  # fast motion is moved in steps of at most this, so walls are never tunnelled
FALL_DEATH_Y = 224 + 48  # below the screen: a lost life

ENEMY_HALF_WIDTH = 12
ENEMY_HEIGHT = 20
ENEMY_SCORE = 100
RING_RADIUS = 8
RING_SCORE = 10
SPIKE_HEIGHT = 16

# Sonic 1's end-of-act time bonus: (seconds under which it is paid, bonus).
TIME_BONUS = ((30, 50000), (45, 10000), (60, 5000), (90, 4000), (120, 3000), (180, 2000), (240, 1000))
RING_BONUS = 100


class PlayerState:
    """Everything that changes during an episode (the level itself is immutable)."""

    __slots__ = (
        "ball",
        "charge",
        "charging",
        "crouching",
        "dead",
        "enemy_mask",
        "facing",
        "frame",
        "held",
        "hurt",
        "in_water",
        "invulnerable",
        "jumping",
        "level_end_bonus",
        "lives",
        "on_ground",
        "ring_mask",
        "rings",
        "rolling",
        "score",
        "vx",
        "vy",
        "won",
        "x",
        "y",
    )

    def __init__(self, x: float, y: float, lives: int = 3) -> None:
        self.x = x  # centre, level pixels
        self.y = y  # feet, screen pixels (y grows downwards)
        self.vx = 0.0
        self.vy = 0.0
        self.on_ground = True
        self.jumping = False  # airborne by a jump (releasing jump cuts it short)
        self.rolling = False  # rolling on the ground
        self.ball = False  # curled up (rolling or jumping): destroys enemies
        self.crouching = False
        self.charging = False  # a spin dash is charged
        self.charge = 0.0
        self.facing = 1
        self.hurt = False  # knocked back, no control until landing
        self.in_water = False  # below the water line in the previous frame
        self.invulnerable = 0  # frames left
        self.rings = 0
        self.lives = lives
        self.score = 0
        self.frame = 0  # frames since reset
        self.held = 0  # buttons held in the previous frame (jump acts on a new press)
        self.ring_mask = 0  # bit i set: ring i collected
        self.enemy_mask = 0  # bit i set: enemy i destroyed
        self.dead = False
        self.won = False
        self.level_end_bonus = 0

    def clone(self) -> PlayerState:
        """An independent copy (all fields are immutable scalars)."""
        other = PlayerState.__new__(PlayerState)
        for name in PlayerState.__slots__:
            setattr(other, name, getattr(self, name))
        return other

    def key(self) -> tuple:
        """A coarse summary for search deduplication (8 px cells, 0.5 px/frame speed bins)."""
        return (
            int(self.x) >> 3,
            int(self.y) >> 3,
            round(self.vx * 2),
            round(self.vy),
            self.on_ground,
            self.ball,
            self.crouching,
            self.charge > 0,
        )


def new_player(layout: Layout) -> PlayerState:
    """Sonic standing at the level's start."""
    x = layout.start_x
    return PlayerState(float(x), float(min(layout.ground[x - SENSOR_DX], layout.ground[x + SENSOR_DX])))


def enemy_position(layout: Layout, index: int, frame: int) -> tuple[float, float, int]:
    """Enemy ``index``'s centre x, feet y and walking direction (+1/-1) at ``frame`` (a patrol)."""
    left = layout.enemy_left[index]
    span = layout.enemy_right[index] - left
    t = (frame * layout.enemy_speed[index] + layout.enemy_phase[index]) % (2 * span)
    if t < span:
        return left + t, layout.enemy_y[index], 1
    return left + 2 * span - t, layout.enemy_y[index], -1


def _ground_under(ground: list[int], x: float) -> int:
    xi = int(x)
    a = ground[xi - SENSOR_DX]
    b = ground[xi + SENSOR_DX]
    return a if a < b else b


def _hurt(st: PlayerState, away_from_x: float) -> None:
    if st.invulnerable > 0 or st.hurt:
        return
    if st.rings == 0:
        st.dead = True
        st.lives -= 1
        return
    st.rings = 0
    st.hurt = True
    st.on_ground = False
    st.jumping = st.rolling = st.ball = st.crouching = st.charging = False
    st.charge = 0.0
    direction = 1.0 if st.x >= away_from_x else -1.0
    st.vx = direction * HURT_BOUNCE[0]
    st.vy = -HURT_BOUNCE[1]
    st.invulnerable = INVULNERABLE_FRAMES


def _ground_control(st: PlayerState, layout: Layout, m: Medium, buttons: int, pressed: int) -> None:
    left = buttons & LEFT
    right = buttons & RIGHT
    down = buttons & DOWN
    vx = st.vx
    if not st.rolling and not st.crouching and down and not (left or right) and abs(vx) < ROLL_MIN_SPEED:
        st.crouching = True
    if st.crouching:
        if down:
            vx = 0.0
            if pressed & JUMP:
                st.charging = True
                st.charge = min(st.charge + SPINDASH_CHARGE_STEP, SPINDASH_MAX_CHARGE)
            else:
                st.charge -= st.charge / 32.0
            st.vx = vx
            return
        st.crouching = False
        if st.charging:
            st.charging = False
            st.vx = st.facing * (SPINDASH_BASE_SPEED + st.charge / 2.0)
            st.charge = 0.0
            st.rolling = st.ball = True
            return
        st.charge = 0.0
    if pressed & JUMP:
        st.vy = -m.jump_speed
        st.on_ground = False
        st.jumping = True
        st.ball = True
        return
    sine = layout.slope[int(st.x)]
    if st.rolling:
        if (left and vx > 0) or (right and vx < 0):
            vx -= ROLL_DECEL if vx > 0 else -ROLL_DECEL
        if vx > 0:
            vx = max(vx - ROLL_FRICTION, 0.0)
        elif vx < 0:
            vx = min(vx + ROLL_FRICTION, 0.0)
        downhill = (sine > 0) == (vx > 0)
        vx += (SLOPE_ROLL_DOWN if downhill else SLOPE_ROLL_UP) * sine
        if abs(vx) < UNROLL_SPEED:
            st.rolling = st.ball = False
    else:
        if down and abs(vx) >= ROLL_MIN_SPEED:
            st.rolling = st.ball = True
        elif left:
            st.facing = -1
            if vx > 0:
                vx = vx - m.decel if vx > m.decel else -0.5
            elif vx > -m.top_speed:
                vx = max(vx - m.accel, -m.top_speed)
        elif right:
            st.facing = 1
            if vx < 0:
                vx = vx + m.decel if vx < -m.decel else 0.5
            elif vx < m.top_speed:
                vx = min(vx + m.accel, m.top_speed)
        elif vx > 0:
            vx = max(vx - m.friction, 0.0)
        elif vx < 0:
            vx = min(vx + m.friction, 0.0)
        if vx != 0.0 or abs(sine) > 0.3:
            vx += SLOPE_WALK * sine
    st.vx = max(-MAX_SPEED, min(MAX_SPEED, vx))


def _air_control(st: PlayerState, m: Medium, buttons: int) -> None:
    vx = st.vx
    if not st.hurt:
        if buttons & LEFT:
            st.facing = -1
            if vx > -m.top_speed:
                vx = max(vx - m.air_accel, -m.top_speed)
        elif buttons & RIGHT:
            st.facing = 1
            if vx < m.top_speed:
                vx = min(vx + m.air_accel, m.top_speed)
        if st.jumping and not buttons & JUMP and st.vy < -m.jump_release_speed:
            st.vy = -m.jump_release_speed
    if -AIR_DRAG_VY < st.vy < 0:
        vx -= vx / 32.0
    st.vx = vx
    st.vy = min(st.vy + m.gravity, MAX_FALL_SPEED)


def _move(st: PlayerState, layout: Layout) -> None:
    ground = layout.ground
    vx = st.vx
    steps = int(abs(vx) / SUBSTEP_PX) + 1
    dx = vx / steps
    x, y = st.x, st.y
    last = layout.width - HALF_WIDTH - 1
    for _ in range(steps):
        if dx == 0.0:
            break
        nx = x + dx
        front = int(nx + HALF_WIDTH) if dx > 0 else int(nx - HALF_WIDTH)
        limit = y - (STEP_UP_PX if st.on_ground else 4)
        if nx < HALF_WIDTH + 1 or nx > last or ground[front] < limit:
            st.vx = 0.0
            if st.rolling:
                st.rolling = st.ball = False
            break
        x = nx
        if st.on_ground:
            under = _ground_under(ground, x)
            if under >= PIT:
                st.on_ground = False
            elif under <= y or under - y <= STICK_DOWN_PX + abs(dx):
                y = float(under)
            else:
                st.on_ground = False
    if not st.on_ground:
        ny = y + st.vy
        if st.vy >= 0:
            under = _ground_under(ground, x)
            if ny >= under and y <= under + STEP_UP_PX:
                ny = float(under)
                st.on_ground = True
                st.vy = 0.0
                st.jumping = st.ball = st.rolling = False
                if st.hurt:
                    st.hurt = False
                    st.vx = 0.0
        y = ny
    st.x, st.y = x, y


def _touch_objects(st: PlayerState, layout: Layout) -> None:
    x, y = st.x, st.y
    height = BALL_HEIGHT if st.ball else STAND_HEIGHT
    top = y - height
    # spikes: three samples across the body (a spike bed is at least 16 px wide)
    spike_top = layout.spike_top
    xi = int(x)
    for sx in (xi - HALF_WIDTH + 3, xi, xi + HALF_WIDTH - 3):
        if y > spike_top[sx] + 2:
            _hurt(st, sx)
            if st.dead:
                return
            break
    # rings
    rx = layout.ring_x
    lo = bisect_left(rx, x - HALF_WIDTH - RING_RADIUS)
    hi = bisect_right(rx, x + HALF_WIDTH + RING_RADIUS, lo)
    for i in range(lo, hi):
        bit = 1 << i
        if not st.ring_mask & bit and top - RING_RADIUS < layout.ring_y[i] < y + RING_RADIUS:
            st.ring_mask |= bit
            st.rings += 1
            st.score += RING_SCORE
    # enemies (sorted by the left end of their patrol)
    el = layout.enemy_left
    reach = HALF_WIDTH + ENEMY_HALF_WIDTH
    lo = bisect_left(el, x - reach - layout.max_patrol_px)
    hi = bisect_right(el, x + reach, lo)
    for i in range(lo, hi):
        bit = 1 << i
        if st.enemy_mask & bit:
            continue
        ex, ey, _ = enemy_position(layout, i, st.frame)
        if abs(ex - x) < reach and top < ey and y > ey - ENEMY_HEIGHT:
            if st.ball:
                st.enemy_mask |= bit
                st.score += ENEMY_SCORE
                if not st.on_ground and st.vy > 0:
                    st.vy = -st.vy
            else:
                _hurt(st, ex)
                if st.dead:
                    return


def _finish(st: PlayerState) -> None:
    st.won = True
    seconds = st.frame // 60
    bonus = next((b for limit, b in TIME_BONUS if seconds < limit), 0)
    st.level_end_bonus = bonus + RING_BONUS * st.rings
    st.score += st.level_end_bonus


def step(layout: Layout, st: PlayerState, buttons: int) -> None:
    """Advance ``st`` by one frame with ``buttons`` (bits JUMP, DOWN, LEFT, RIGHT) held."""
    st.frame += 1
    if st.dead or st.won:
        return
    pressed = buttons & ~st.held
    st.held = buttons
    if st.hurt:
        buttons = pressed = 0
    in_water = st.y - BALL_HEIGHT // 2 > layout.water_y
    if st.in_water and not in_water and st.vy < 0:
        st.vy = max(st.vy * WATER_EXIT_BOOST, -MAX_FALL_SPEED)
    st.in_water = in_water
    m = WATER if in_water else AIR
    if st.on_ground:
        _ground_control(st, layout, m, buttons, pressed)
    if not st.on_ground:
        _air_control(st, m, buttons)
    _move(st, layout)
    if st.invulnerable > 0:
        st.invulnerable -= 1
    if st.y > FALL_DEATH_Y or st.frame >= TIME_OVER_FRAMES:
        st.dead = True
        st.lives -= 1
        return
    _touch_objects(st, layout)
    if not st.dead and st.x >= layout.goal_x:
        _finish(st)
