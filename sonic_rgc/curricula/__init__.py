"""Curricula: which task each episode is played on (Joint, EPOpt-eps, the Reward-guided Curriculum).

Pure Python and numpy: nothing here imports torch, the environments, or anything else of the
project but :mod:`sonic_rgc.errors`. The protocol is in :mod:`sonic_rgc.curricula.base`, the
Exp3.S bandit math in :mod:`sonic_rgc.curricula.exp3s`, the names in
:mod:`sonic_rgc.curricula.registry`.
"""

from sonic_rgc.curricula.base import Choice, Curriculum, Round, RoundOutcome, Task, TaskSpace
from sonic_rgc.curricula.epopt import EPOpt, EPOptOptions
from sonic_rgc.curricula.exp3s import MultiExp3S, PayoffScaler
from sonic_rgc.curricula.joint import JointOptions, JointSampling
from sonic_rgc.curricula.registry import CURRICULA, make_curriculum, make_options
from sonic_rgc.curricula.rgc import RewardGuidedCurriculum, RgCOptions

__all__ = [
    "CURRICULA",
    "Choice",
    "Curriculum",
    "EPOpt",
    "EPOptOptions",
    "JointOptions",
    "JointSampling",
    "MultiExp3S",
    "PayoffScaler",
    "RewardGuidedCurriculum",
    "RgCOptions",
    "Round",
    "RoundOutcome",
    "Task",
    "TaskSpace",
    "make_curriculum",
    "make_options",
]
