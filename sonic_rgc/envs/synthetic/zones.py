"""Every zone's look and every generator knob, in one table (the place to tune difficulty).

A level is named by its game and state (``GreenHillZone.Act2``). The *zone* picks a :class:`ZoneSpec`
from :data:`ZONES`: a :class:`Theme` (what the zone looks like) and :class:`GeneratorKnobs` (what its
levels are made of). The *act* only picks the layout seed (see ``level_spec.level_seed``), so acts of one
zone share a look and a difficulty profile but differ in their arrangement of obstacles.

To change how hard the levels are, or how much the held-out acts differ from the training acts, edit
the knobs here; nothing else in the package holds a generator constant.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from sonic_rgc.errors import ConfigError, check_non_negative_int

Color = tuple[int, int, int]

#: Obstacle kinds the generator knows (the keys of ``GeneratorKnobs.obstacle_weights``):
#: ``wall`` a step up that must be jumped; ``drop`` a step down; ``pit`` a gap (falling in loses a
#: life); ``spikes`` a bed of spikes on the ground (touching hurts); ``enemy`` a patrolling enemy;
#: ``ramp`` a steep slope up that needs momentum (a run-up, a roll or a spin dash); ``basin`` a dip
#: under the water line where Sonic is slow (only where the zone has water).
OBSTACLE_KINDS = ("wall", "drop", "pit", "spikes", "enemy", "ramp", "basin")

#: Background patterns and ground textures that ``render`` can draw.
BACKGROUND_KINDS = ("hills", "mountains", "buildings", "stars", "bricks", "pipes", "waves", "checker")
TEXTURE_KINDS = ("checker", "bricks", "stripes", "diagonal", "dots", "blocks", "noise", "zigzag")

# What the physics allows (see physics.py): a full jump rises about 93 px in air and in water, and a
# running jump clears well over 200 px. The generator stays inside these bounds with a margin so
# that every level it makes is completable; the solver test proves it level by level.
MAX_WALL_HEIGHT_PX = 72
MAX_PIT_WIDTH_PX = 176
MAX_SPIKE_WIDTH_PX = 80
MIN_RUNUP_PX = 32


@dataclass(frozen=True)
class Theme:
    """A zone's look: colours and the procedural patterns of its background and ground tiles."""

    sky_top: Color  # sky colour at the top of the screen (vertical gradient to sky_bottom)
    sky_bottom: Color  # sky colour at the bottom of the screen
    background: str  # background pattern, one of BACKGROUND_KINDS
    background_color: Color  # colour of the background pattern's shapes
    background_shade: Color  # second background colour (shading, windows, stripes)
    ground_top: Color  # the band on top of the ground (grass, metal rim...)
    ground_a: Color  # first colour of the ground texture
    ground_b: Color  # second colour of the ground texture
    texture: str  # ground texture, one of TEXTURE_KINDS
    tile_px: int = 16  # texture period in pixels
    enemy_color: Color = (200, 40, 40)  # main colour of the zone's enemies
    water_color: Color = (40, 90, 200)  # tint of the water, where the zone has water


@dataclass(frozen=True)
class GeneratorKnobs:
    """The procedural generator's parameters for one zone (lengths in pixels, speeds in px/frame)."""

    length_px: int = 8500  # distance from the start to the goal post
    ground_y_px: tuple[int, int] = (104, 200)  # highest and lowest ground surface (screen is 224 high)
    runup_px: tuple[int, int] = (96, 320)  # flat ground between two obstacles (min, max)
    combo_prob: float = 0.15  # chance that an obstacle follows the previous one after only MIN_RUNUP_PX
    obstacle_weights: dict[str, float] = field(  # relative frequency of each of OBSTACLE_KINDS
        default_factory=lambda: {"wall": 3, "drop": 2, "pit": 3, "spikes": 2, "enemy": 3, "ramp": 1}
    )
    wall_height_px: tuple[int, int] = (32, 64)  # height of a wall to jump (at most MAX_WALL_HEIGHT_PX)
    drop_height_px: tuple[int, int] = (24, 64)  # height of a step down
    pit_width_px: tuple[int, int] = (48, 128)  # width of a pit (at most MAX_PIT_WIDTH_PX)
    pit_landing_px: tuple[int, int] = (-16, 32)  # landing ground minus take-off ground (+ = lower)
    spike_width_px: tuple[int, int] = (16, 48)  # width of a spike bed (at most MAX_SPIKE_WIDTH_PX)
    enemy_patrol_px: tuple[int, int] = (48, 144)  # length of an enemy's patrol path
    enemy_speed: tuple[float, float] = (0.5, 1.25)  # enemy walking speed, px/frame
    enemy_pair_prob: float = 0.25  # chance that an enemy segment holds two enemies
    ramp_rise_px: tuple[int, int] = (48, 88)  # height gained by a steep ramp
    ramp_slope: float = 1.0  # rise per pixel of a steep ramp (1.0 = 45 degrees)
    roughness_px: float = 6.0  # amplitude of the gentle hills on flat ground (0 = flat)
    hill_period_px: tuple[int, int] = (160, 400)  # wavelength of those hills
    water_y_px: int | None = None  # water line (screen y); below it Sonic is slow; None = no water
    basin_depth_px: tuple[int, int] = (32, 56)  # how far a basin's floor lies below the water line
    basin_length_px: tuple[int, int] = (160, 320)  # length of a basin's floor
    basin_enemy_prob: float = 0.5  # chance of an enemy patrolling a basin's floor (at the slowest speed)
    ring_row_prob: float = 0.35  # chance of a row of rings over a stretch of flat ground
    hazard_ramp_px: int = 2500  # lethal obstacles phase in linearly over this distance from the start

    def __post_init__(self) -> None:
        unknown = set(self.obstacle_weights) - set(OBSTACLE_KINDS)
        if unknown:
            raise ConfigError(f"unknown obstacle kinds {sorted(unknown)}; known: {OBSTACLE_KINDS}")
        if not any(w > 0 for w in self.obstacle_weights.values()):
            raise ConfigError("obstacle_weights: at least one obstacle kind needs a positive weight")
        if self.obstacle_weights.get("basin", 0) > 0 and self.water_y_px is None:
            raise ConfigError("obstacle_weights: 'basin' needs water (set water_y_px)")
        checks = [
            ("wall_height_px", self.wall_height_px, 8, MAX_WALL_HEIGHT_PX),
            ("pit_width_px", self.pit_width_px, 16, MAX_PIT_WIDTH_PX),
            ("spike_width_px", self.spike_width_px, 16, MAX_SPIKE_WIDTH_PX),
            ("runup_px", self.runup_px, MIN_RUNUP_PX, 4000),
        ]
        check_non_negative_int("hazard_ramp_px", self.hazard_ramp_px, note="0 = no ramp")
        for name, (lo, hi), least, most in checks:
            if not least <= lo <= hi <= most:
                raise ConfigError(
                    f"{name} must be (min, max) with {least} <= min <= max <= {most} (completability), "
                    f"got {(lo, hi)}"
                )


@dataclass(frozen=True)
class ZoneSpec:
    """One zone of one game: its id (as in the game), look and generator knobs."""

    game: str  # game name without the -v0 suffix
    zone: str  # zone name as in the state names (GreenHillZone)
    zone_id: int  # the zone number the Sonic integration reports in info["zone"]
    theme: Theme
    knobs: GeneratorKnobs


_BASE = GeneratorKnobs()
S1 = "SonicTheHedgehog-Genesis"
S2 = "SonicTheHedgehog2-Genesis"


def _spec(game: str, zone: str, zone_id: int, theme: Theme, **knobs: object) -> ZoneSpec:
    return ZoneSpec(game, zone, zone_id, theme, replace(_BASE, **knobs))


def _weights(**weights: float) -> dict[str, float]:
    return dict(weights)


_SPECS = [
    # ---- Sonic 1 ----
    _spec(
        S1,
        "GreenHillZone",
        0,
        Theme(
            (90, 140, 255),
            (190, 220, 255),
            "hills",
            (60, 170, 70),
            (30, 120, 50),
            (40, 200, 40),
            (170, 100, 40),
            (110, 60, 20),
            "checker",
        ),
        roughness_px=10.0,
        obstacle_weights=_weights(wall=3, drop=2, pit=3, spikes=1, enemy=3, ramp=2),
    ),
    _spec(
        S1,
        "MarbleZone",
        2,
        Theme(
            (60, 20, 80),
            (150, 60, 60),
            "bricks",
            (110, 60, 130),
            (80, 40, 100),
            (120, 200, 60),
            (120, 120, 160),
            (80, 80, 120),
            "blocks",
            enemy_color=(230, 140, 30),
        ),
        roughness_px=2.0,
        spike_width_px=(32, 64),
        obstacle_weights=_weights(wall=3, drop=2, pit=3, spikes=4, enemy=2, ramp=1),
    ),
    _spec(
        S1,
        "SpringYardZone",
        4,
        Theme(
            (40, 30, 90),
            (200, 90, 160),
            "buildings",
            (70, 50, 120),
            (240, 200, 90),
            (230, 120, 200),
            (90, 60, 160),
            (60, 40, 120),
            "dots",
            enemy_color=(60, 200, 220),
        ),
        roughness_px=8.0,
        enemy_patrol_px=(64, 160),
        obstacle_weights=_weights(wall=2, drop=2, pit=2, spikes=3, enemy=4, ramp=2),
    ),
    _spec(
        S1,
        "LabyrinthZone",
        1,
        Theme(
            (20, 50, 40),
            (40, 90, 70),
            "bricks",
            (25, 60, 45),
            (15, 40, 30),
            (150, 160, 60),
            (90, 130, 60),
            (60, 90, 40),
            "bricks",
            water_color=(20, 70, 170),
        ),
        roughness_px=0.0,
        water_y_px=150,
        length_px=6500,
        obstacle_weights=_weights(wall=3, drop=1, pit=2, spikes=2, enemy=2, ramp=0, basin=4),
    ),
    _spec(
        S1,
        "StarLightZone",
        3,
        Theme(
            (5, 5, 30),
            (40, 20, 80),
            "stars",
            (250, 250, 200),
            (120, 120, 255),
            (200, 200, 230),
            (60, 60, 110),
            (100, 100, 160),
            "stripes",
            enemy_color=(250, 220, 40),
        ),
        roughness_px=14.0,
        pit_width_px=(64, 144),
        obstacle_weights=_weights(wall=2, drop=3, pit=4, spikes=1, enemy=2, ramp=3),
    ),
    _spec(
        S1,
        "ScrapBrainZone",
        5,
        Theme(
            (80, 70, 60),
            (170, 140, 110),
            "pipes",
            (120, 110, 100),
            (90, 80, 70),
            (180, 180, 180),
            (110, 110, 120),
            (70, 70, 80),
            "diagonal",
            enemy_color=(240, 60, 160),
        ),
        roughness_px=0.0,
        wall_height_px=(40, 72),
        combo_prob=0.3,
        obstacle_weights=_weights(wall=4, drop=2, pit=3, spikes=3, enemy=3, ramp=1),
    ),
    # ---- Sonic 2 ----
    _spec(
        S2,
        "EmeraldHillZone",
        0,
        Theme(
            (40, 120, 240),
            (120, 220, 250),
            "waves",
            (20, 150, 200),
            (220, 240, 255),
            (30, 230, 90),
            (210, 140, 60),
            (150, 80, 30),
            "zigzag",
            enemy_color=(240, 120, 40),
        ),
        roughness_px=12.0,
        obstacle_weights=_weights(wall=2, drop=2, pit=3, spikes=1, enemy=3, ramp=3),
    ),
    _spec(
        S2,
        "ChemicalPlantZone",
        13,
        Theme(
            (20, 40, 90),
            (50, 120, 160),
            "pipes",
            (30, 170, 200),
            (240, 130, 200),
            (250, 220, 40),
            (40, 90, 190),
            (30, 60, 140),
            "blocks",
            water_color=(200, 40, 200),
        ),
        roughness_px=4.0,
        water_y_px=176,
        combo_prob=0.25,
        obstacle_weights=_weights(wall=3, drop=2, pit=2, spikes=2, enemy=3, ramp=2, basin=2),
    ),
    _spec(
        S2,
        "AquaticRuinZone",
        15,
        Theme(
            (100, 170, 120),
            (190, 230, 170),
            "checker",
            (150, 190, 140),
            (120, 160, 110),
            (80, 170, 50),
            (190, 180, 140),
            (140, 130, 90),
            "bricks",
            enemy_color=(200, 60, 220),
            water_color=(30, 120, 160),
        ),
        roughness_px=6.0,
        water_y_px=160,
        length_px=7000,
        obstacle_weights=_weights(wall=3, drop=2, pit=2, spikes=1, enemy=3, ramp=1, basin=3),
    ),
    _spec(
        S2,
        "CasinoNightZone",
        12,
        Theme(
            (10, 10, 40),
            (60, 20, 90),
            "buildings",
            (40, 30, 90),
            (250, 80, 200),
            (250, 250, 100),
            (30, 30, 150),
            (200, 40, 140),
            "checker",
            tile_px=8,
            enemy_color=(60, 240, 120),
        ),
        roughness_px=4.0,
        enemy_speed=(0.75, 1.5),
        obstacle_weights=_weights(wall=2, drop=2, pit=2, spikes=2, enemy=4, ramp=2),
    ),
    _spec(
        S2,
        "HillTopZone",
        7,
        Theme(
            (240, 130, 60),
            (250, 220, 150),
            "mountains",
            (160, 110, 90),
            (120, 80, 70),
            (120, 200, 40),
            (150, 90, 50),
            (110, 60, 30),
            "noise",
            enemy_color=(70, 70, 230),
        ),
        roughness_px=16.0,
        ramp_rise_px=(56, 88),
        obstacle_weights=_weights(wall=3, drop=2, pit=3, spikes=2, enemy=3, ramp=3),
    ),
    _spec(
        S2,
        "MysticCaveZone",
        11,
        Theme(
            (20, 30, 20),
            (60, 70, 40),
            "mountains",
            (50, 80, 50),
            (30, 50, 30),
            (140, 100, 60),
            (100, 80, 120),
            (70, 50, 90),
            "diagonal",
            enemy_color=(240, 200, 60),
        ),
        roughness_px=5.0,
        spike_width_px=(32, 64),
        obstacle_weights=_weights(wall=3, drop=2, pit=3, spikes=4, enemy=2, ramp=1),
    ),
    _spec(
        S2,
        "OilOceanZone",
        10,
        Theme(
            (200, 150, 80),
            (250, 220, 160),
            "waves",
            (230, 190, 110),
            (170, 120, 60),
            (220, 200, 60),
            (60, 130, 80),
            (40, 90, 60),
            "stripes",
            enemy_color=(40, 40, 40),
            water_color=(50, 30, 40),
        ),
        roughness_px=3.0,
        water_y_px=188,
        obstacle_weights=_weights(wall=3, drop=2, pit=3, spikes=2, enemy=3, ramp=1, basin=2),
    ),
    _spec(
        S2,
        "MetropolisZone",
        4,
        Theme(
            (120, 40, 20),
            (230, 120, 60),
            "buildings",
            (90, 40, 40),
            (250, 170, 60),
            (160, 160, 170),
            (140, 90, 50),
            (90, 60, 30),
            "blocks",
            enemy_color=(120, 220, 250),
        ),
        roughness_px=0.0,
        combo_prob=0.3,
        wall_height_px=(40, 72),
        obstacle_weights=_weights(wall=4, drop=3, pit=2, spikes=3, enemy=3, ramp=1),
    ),
    _spec(
        S2,
        "WingFortressZone",
        6,
        Theme(
            (110, 160, 230),
            (230, 240, 250),
            "pipes",
            (180, 190, 210),
            (140, 150, 170),
            (80, 80, 90),
            (160, 150, 140),
            (120, 110, 100),
            "zigzag",
            tile_px=24,
            enemy_color=(250, 90, 40),
        ),
        roughness_px=0.0,
        pit_width_px=(80, 160),
        length_px=9500,
        obstacle_weights=_weights(wall=3, drop=2, pit=5, spikes=2, enemy=2, ramp=1),
    ),
]

#: All zones, keyed by (game without -v0, zone name).
ZONES: dict[tuple[str, str], ZoneSpec] = {(s.game, s.zone): s for s in _SPECS}
