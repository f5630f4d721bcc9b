"""The curricula by name, so a CLI can say ``--curriculum joint|epopt|rgc|plr|tscl`` with its options."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any, NamedTuple

from sonic_rgc.curricula.base import Curriculum, TaskSpace
from sonic_rgc.curricula.epopt import EPOpt, EPOptOptions
from sonic_rgc.curricula.joint import JointOptions, JointSampling
from sonic_rgc.curricula.plr import PLROptions, PrioritizedLevelReplay
from sonic_rgc.curricula.rgc import RewardGuidedCurriculum, RgCOptions
from sonic_rgc.curricula.tscl import TeacherStudentCurriculum, TSCLOptions
from sonic_rgc.errors import ConfigError


class CurriculumEntry(NamedTuple):
    """A registered curriculum: its options dataclass (tyro-ready) and its class."""

    options_type: type
    curriculum_type: type[Curriculum]


CURRICULA: dict[str, CurriculumEntry] = {
    "joint": CurriculumEntry(JointOptions, JointSampling),
    "epopt": CurriculumEntry(EPOptOptions, EPOpt),
    "rgc": CurriculumEntry(RgCOptions, RewardGuidedCurriculum),
    "plr": CurriculumEntry(PLROptions, PrioritizedLevelReplay),
    "tscl": CurriculumEntry(TSCLOptions, TeacherStudentCurriculum),
}
"""Name -> (options dataclass, curriculum class)."""


def make_options(name: str, options: Any = None) -> Any:
    """The options dataclass of curriculum ``name`` from None (defaults), a dict, or the dataclass."""
    options_type = _entry(name).options_type
    if options is None:
        return options_type()
    if isinstance(options, options_type):
        return options
    if isinstance(options, Mapping):
        known = [f.name for f in dataclasses.fields(options_type)]
        unknown = sorted(set(options) - set(known))
        if unknown:
            raise ConfigError(f"{name} options: unknown option(s) {unknown}; the options are {known}")
        return options_type(**options)
    raise ConfigError(
        f"{name} options: expected None, a dict or {options_type.__name__}, got {type(options).__name__}"
    )


def make_curriculum(name: str, task_space: TaskSpace, seed: int, options: Any = None) -> Curriculum:
    """Build curriculum ``name`` over ``task_space``, seeded by ``seed``, with the given options."""
    entry = _entry(name)
    return entry.curriculum_type(task_space, seed, make_options(name, options))


def _entry(name: str) -> CurriculumEntry:
    try:
        return CURRICULA[name]
    except (KeyError, TypeError):
        raise ConfigError(f"curriculum: unknown name {name!r}; choose one of {sorted(CURRICULA)}") from None
