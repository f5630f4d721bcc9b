"""Results of sweeps: read run results, normalise by Joint with bootstrap CIs, tables and figures.

Pure NumPy / SciPy / rliable / matplotlib: nothing here imports torch or the environments, so the
figures can be made on any machine that holds the sweep directory.
"""

from sonic_rgc.results.aggregate import DEFAULT_REPS, Aggregate, Estimate, aggregate
from sonic_rgc.results.errors import NoJointError, NoResultsError, NotASweepError, ResultsError
from sonic_rgc.results.figures import figure2, figure6, learning_curves, read_curriculum
from sonic_rgc.results.load import JOINT_LABEL, MissingRun, RunResult, SweepResults, load_sweep
from sonic_rgc.results.tables import markdown, write_csv, write_markdown

__all__ = [
    "DEFAULT_REPS",
    "JOINT_LABEL",
    "Aggregate",
    "Estimate",
    "MissingRun",
    "NoJointError",
    "NoResultsError",
    "NotASweepError",
    "ResultsError",
    "RunResult",
    "SweepResults",
    "aggregate",
    "figure2",
    "figure6",
    "learning_curves",
    "load_sweep",
    "markdown",
    "read_curriculum",
    "write_csv",
    "write_markdown",
]
