"""Curricula: which task each episode is played on (Joint, EPOpt-eps, the Reward-guided Curriculum,
Prioritized Level Replay, Teacher-Student Curriculum Learning).

Pure Python and numpy: nothing here imports torch, the environments, or anything else of the
project but :mod:`sonic_rgc.errors`. The protocol is in :mod:`sonic_rgc.curricula.base`, the
Exp3.S bandit math in :mod:`sonic_rgc.curricula.exp3s`, the names in
:mod:`sonic_rgc.curricula.registry`.
"""

from sonic_rgc.curricula.base import EPISODE_SCORES, Choice, Curriculum, Round, RoundOutcome, Task, TaskSpace
from sonic_rgc.curricula.epopt import EPOpt, EPOptOptions
from sonic_rgc.curricula.exp3s import MultiExp3S, PayoffScaler
from sonic_rgc.curricula.joint import JointOptions, JointSampling
from sonic_rgc.curricula.plr import PLROptions, PrioritizedLevelReplay
from sonic_rgc.curricula.registry import CURRICULA, make_curriculum, make_options
from sonic_rgc.curricula.rgc import RewardGuidedCurriculum, RgCOptions
from sonic_rgc.curricula.tscl import TeacherStudentCurriculum, TSCLOptions

__all__ = [
    "CURRICULA",
    "EPISODE_SCORES",
    "Choice",
    "Curriculum",
    "EPOpt",
    "EPOptOptions",
    "JointOptions",
    "JointSampling",
    "MultiExp3S",
    "PLROptions",
    "PayoffScaler",
    "PrioritizedLevelReplay",
    "RewardGuidedCurriculum",
    "RgCOptions",
    "Round",
    "RoundOutcome",
    "TSCLOptions",
    "Task",
    "TaskSpace",
    "TeacherStudentCurriculum",
    "make_curriculum",
    "make_options",
]
