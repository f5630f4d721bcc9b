"""Sweeps for Figure 2: every (split, curriculum, seed) trained and evaluated, locally or with Ray.

``spec`` resolves a :class:`SweepConfig` into a plan (``sweep.json``), ``runner`` brings one run to
done in subprocesses, ``status`` reads where runs stand from disk, ``local`` and ``ray_launcher``
execute the runs, ``driver`` ties them together.
"""

from sonic_rgc.sweep.driver import SweepOutcome, check_outcome, run_sweep
from sonic_rgc.sweep.spec import CurriculumSpec, RunSpec, SweepConfig, SweepPlan, build_plan, parse_curriculum

__all__ = [
    "CurriculumSpec",
    "RunSpec",
    "SweepConfig",
    "SweepOutcome",
    "SweepPlan",
    "build_plan",
    "check_outcome",
    "parse_curriculum",
    "run_sweep",
]
