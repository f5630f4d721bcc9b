"""The curricula by name, so a CLI can say ``--curriculum joint|epopt|rgc|plr|tscl`` with its options."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

from sonic_rgc.curricula.base import Curriculum, TaskSpace
from sonic_rgc.curricula.epopt import EPOpt
from sonic_rgc.curricula.joint import JointSampling
from sonic_rgc.curricula.plr import PrioritizedLevelReplay
from sonic_rgc.curricula.rgc import RewardGuidedCurriculum
from sonic_rgc.curricula.tscl import TeacherStudentCurriculum
from sonic_rgc.errors import ConfigError

CURRICULA: dict[str, type[Curriculum]] = {
    cls.name: cls
    for cls in (
        JointSampling,
        EPOpt,
        RewardGuidedCurriculum,
        PrioritizedLevelReplay,
        TeacherStudentCurriculum,
    )
}
"""Name -> curriculum class; each class names its own options dataclass (``options_type``)."""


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
    return _entry(name)(task_space, seed, make_options(name, options))


def _entry(name: str) -> type[Curriculum]:
    try:
        return CURRICULA[name]
    except (KeyError, TypeError):
        raise ConfigError(f"curriculum: unknown name {name!r}; choose one of {sorted(CURRICULA)}") from None
