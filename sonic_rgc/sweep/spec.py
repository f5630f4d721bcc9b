"""What a sweep is: its documented config, curriculum specs, and the resolved plan of runs.

A plan is the cross product splits x curricula x seeds. It is saved as ``sweep.json`` (the contract the
results code reads) so a later invocation can check that it continues the same sweep.
"""

from __future__ import annotations

import dataclasses
import json
import os
import shlex
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal

import tyro

from sonic_rgc.curricula.registry import CURRICULA, make_options
from sonic_rgc.errors import ConfigError, PathError, SonicRgcError, check_number, check_positive_int
from sonic_rgc.fsutil import atomic_write_json, os_reason
from sonic_rgc.levels import load_split
from sonic_rgc.rundir import RUNS, run_name

Launcher = Literal["local", "ray"]

SWEEP_JSON = "sweep.json"
"""The resolved plan, in the sweep directory."""

PLAN_SETTINGS = ("total_steps", "train_args", "eval_episodes", "eval_args", "curve_points")
"""Plan keys every run shares: a sweep directory can only be continued (or extended) with the same ones."""

SWEEP_TRAIN_FLAGS = ("--split", "--curriculum", "--seed", "--total-steps", "--run-dir", "--resume", "--force")
"""Train options the sweep sets per run; they may not appear in ``train_args``."""

CURVE_TRAIN_FLAGS = ("--checkpoint-interval-steps", "--keep-checkpoints")
"""Train options the sweep sets when ``curve_points`` > 0."""

SWEEP_EVAL_FLAGS = ("--levels", "--episodes", "--out-dir")
"""Evaluate options the sweep sets per evaluation; they may not appear in ``eval_args``."""


def default_max_parallel() -> int:
    """Half the cores: each run is a learner thread plus its env worker processes."""
    return max(1, (os.cpu_count() or 2) // 2)


@dataclass
class SweepConfig:
    """Train and evaluate every (split, curriculum, seed) of a Figure 2 sweep, resumably.

    Values of --train-args and --eval-args begin with "--", so join them to the flag with "=" and
    quote them: --train-args="--preset cpu --backend synthetic". They are split like a shell line.
    Running the same command again continues the sweep (done runs are skipped, interrupted ones
    resumed, failed ones retried); more splits, curricula or seeds extend it, and runs that never
    started may be left out again; other changes to an existing sweep directory are refused (use a
    new one).
    """

    out_dir: Annotated[Path, tyro.conf.Positional]
    """The sweep directory (sweep.json, status.json, runs/). Also accepted as --out-dir DIR."""
    splits: list[str]
    """Split names (files in splits/, e.g. sonic1-split1) or paths of split CSV files."""
    curricula: list[str] = field(default_factory=lambda: ["joint", "epopt:epsilon=0.2", "rgc"])
    """Curriculum specs NAME[:key=value,...], e.g. joint, rgc, epopt:epsilon=0.2 (the options are
    fields of the curriculum's options, as train.py's --NAME.key)."""
    seeds: list[int] = field(default_factory=list)
    """Seeds of the runs (each split x curriculum is trained once per seed)."""
    num_seeds: int | None = None
    """Shorthand for --seeds 0 1 ... K-1 (give this or --seeds)."""
    total_steps: int = 200_000
    """Training budget of every run in agent steps (train.py --total-steps; the same default)."""
    train_args: str = ""
    """Extra train.py options for every run, e.g. --train-args="--preset cpu --backend synthetic
    --env.time-limit-steps 1500" (the "=" keeps the value from being read as an option)."""
    eval_episodes: int = 10
    """Evaluation episodes per level (evaluate.py --episodes)."""
    eval_args: str = ""
    """Extra evaluate.py options for every evaluation, e.g. --eval-args="--time-limit-steps 1500"."""
    curve_points: int = 0
    """K > 0: learning curves of K evenly spaced points: each run checkpoints every total_steps / K
    steps (keeping K), and each periodic checkpoint is evaluated on the test levels (the final one,
    at total_steps, is evaluated anyway); 0: only the final checkpoint is evaluated."""
    launcher: Launcher = "local"
    """local: a pool of runs on this machine; ray: one Ray task per run (local or existing cluster)."""
    max_parallel: int = field(default_factory=default_max_parallel)
    """Runs at once (local launcher, and the size of a Ray cluster started here). Default: half the
    cores, because each run is a learner thread plus its env worker processes."""
    cpus_per_run: int | None = None
    """CPU cores per run: the Ray task's num_cpus and its learner's --torch-threads (the env worker
    processes come on top; a --torch-threads in --train-args takes precedence). Default: 1 when runs
    share the machine (Ray, or max_parallel > 1), else the trainer's own default."""
    gpus_per_run: float = 0.0
    """GPUs per Ray task (num_gpus; fractions share a GPU). Use with --train-args="--device cuda"."""
    ray_address: str | None = None
    """Ray cluster to join ("auto" or host:port); None starts a local cluster. Every node must see the
    sweep directory (and the repository, when sonic-rgc is not installed) at the same path."""
    store: Path | None = None
    """A results store that outlives the machine (a folder inside the repository, committed as the
    sweep goes, e.g. docs/results/NAME): each finished run's small files are exported there (no
    checkpoints, TensorBoard or replay), and the runs it holds complete are restored from it first,
    so the same command on a fresh machine trains only the rest. figure2.py reads it like a sweep."""
    restart_interrupted: bool = False
    """Start runs that were interrupted mid-training over (--force) instead of resuming them. A
    resumed run continues from its newest checkpoint with an empty replay (the sweep does not save
    replays) and fresh environment seeds, so it is not the run an uninterrupted one would have
    been; comparisons that hold learning equal start such runs over."""
    dry_run: bool = False
    """Print the plan and each run's state on disk; train nothing, write nothing."""


@dataclass(frozen=True)
class CurriculumSpec:
    """A parsed ``NAME[:key=value,...]``: the curriculum, its typed options, and its label."""

    name: str
    options: dict[str, Any]

    @property
    def label(self) -> str:
        """``NAME`` alone, else ``NAME-keyVALUE-...`` (e.g. ``epopt-epsilon0.2``)."""
        return "-".join([self.name, *(f"{key}{value}" for key, value in self.options.items())])

    @property
    def spec(self) -> str:
        """The canonical spec text (options in the options dataclass's field order)."""
        if not self.options:
            return self.name
        return f"{self.name}:" + ",".join(f"{key}={value}" for key, value in self.options.items())

    def train_args(self) -> list[str]:
        """``--curriculum NAME --NAME.key VALUE ...`` for train.py."""
        return ["--curriculum", self.name, *option_flags(self.name, self.options)]


def option_flags(prefix: str, options: dict[str, Any]) -> list[str]:
    """tyro's flags for a nested options dataclass's fields: ``--PREFIX.key VALUE`` (a tuple gives its
    values in turn), and ``--PREFIX.key`` / ``--PREFIX.no-key`` for booleans."""
    args: list[str] = []
    for key, value in options.items():
        name = key.replace("_", "-")
        if isinstance(value, bool):
            args.append(f"--{prefix}.{name}" if value else f"--{prefix}.no-{name}")
        else:
            args += [f"--{prefix}.{name}", *map(str, value if isinstance(value, tuple) else (value,))]
    return args


def _coerce(name: str, key: str, text: str, hint: Any) -> Any:
    """Convert ``text`` to the option's annotated type (int, float, bool, str, Literal, Optional)."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin is typing.Union or type(hint).__name__ == "UnionType":
        if type(None) in args and text.lower() == "none":
            return None
        for arg in (a for a in args if a is not type(None)):
            try:
                return _coerce(name, key, text, arg)
            except ConfigError:
                continue
        raise ConfigError(f"curriculum {name}: option {key}={text!r} is not a valid {hint}")
    if origin is Literal:
        if text not in [str(a) for a in args]:
            raise ConfigError(f"curriculum {name}: option {key} must be one of {list(args)}, got {text!r}")
        return next(a for a in args if str(a) == text)
    if hint is bool:
        if text.lower() not in ("true", "false"):
            raise ConfigError(f"curriculum {name}: option {key} must be true or false, got {text!r}")
        return text.lower() == "true"
    if hint in (int, float):
        try:
            return hint(text)
        except ValueError:
            kind = "an integer" if hint is int else "a number"
            raise ConfigError(f"curriculum {name}: option {key} must be {kind}, got {text!r}") from None
    return text


def parse_curriculum(spec: str) -> CurriculumSpec:
    """Parse and validate ``NAME[:key=value,...]`` against the curriculum's options dataclass."""
    name, _, rest = spec.strip().partition(":")
    if name not in CURRICULA:
        raise ConfigError(
            f"curriculum spec {spec!r}: unknown curriculum {name!r}; choose one of {sorted(CURRICULA)}"
        )
    options_type = CURRICULA[name].options_type
    hints = typing.get_type_hints(options_type)
    fields = [f.name for f in dataclasses.fields(options_type)]
    given: dict[str, Any] = {}
    for item in filter(None, (part.strip() for part in rest.split(","))):
        key, sep, text = item.partition("=")
        key = key.strip().replace("-", "_")
        if not sep or not text.strip():
            raise ConfigError(f"curriculum spec {spec!r}: expected key=value, got {item!r}")
        if key not in fields:
            raise ConfigError(
                f"curriculum spec {spec!r}: {name} has no option {key!r}; its options are {fields}"
            )
        if key in given:
            raise ConfigError(f"curriculum spec {spec!r}: option {key!r} given twice")
        given[key] = _coerce(name, key, text.strip(), hints[key])
    make_options(name, given)  # the options dataclass checks the ranges
    return CurriculumSpec(name, {key: given[key] for key in fields if key in given})


def check_run_name(name: object) -> str:
    """``name`` if it names a folder directly inside ``runs/``, else a ConfigError: a run's name becomes
    a path in sweep directories and results stores (read back from their ``sweep.json``), so a name
    with a path separator (an absolute one too), ``..`` or a leading dot (hidden files, the temporary
    files of writes) would reach outside them or be taken for something else."""
    if not isinstance(name, str) or not name or name.startswith(".") or any(c in name for c in "/\\\0"):
        raise ConfigError(
            f"run name {name!r} is not a plain folder name (no path separator, no leading dot, not "
            "absolute); a run lives in runs/<name>"
        )
    return name


@dataclass(frozen=True)
class RunSpec:
    """One run of the sweep: ``<split-stem>-<label>-s<seed>``."""

    name: str
    split: str
    curriculum: str
    options: dict[str, Any]
    label: str
    seed: int

    def __post_init__(self) -> None:
        check_run_name(self.name)

    def root(self, sweep_dir: Path) -> Path:
        """The run's directory in ``sweep_dir``: ``runs/<name>``."""
        return Path(sweep_dir) / RUNS / self.name

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def spec(self) -> CurriculumSpec:
        return CurriculumSpec(self.curriculum, dict(self.options))


@dataclass(frozen=True)
class SweepPlan:
    """The resolved sweep: what ``sweep.json`` holds."""

    splits: list[str]
    curricula: list[str]
    seeds: list[int]
    total_steps: int
    train_args: list[str]
    eval_episodes: int
    eval_args: list[str]
    curve_points: int
    runs: list[RunSpec]

    def to_dict(self) -> dict[str, Any]:
        data = dataclasses.asdict(self)
        data["runs"] = [run.to_dict() for run in self.runs]
        return data

    def launch_order(self) -> list[RunSpec]:
        """The runs in the order they are started: seed by seed (each seed's splits x curricula
        together), so a sweep stopped part way, or run in parts over several machines, leaves every
        cell with the same number of finished seeds, give or take one."""
        return sorted(self.runs, key=lambda run: run.seed)

    @property
    def checkpoint_interval_steps(self) -> int:
        """Interval giving ``curve_points`` periodic checkpoints within the budget (rounded up)."""
        return -(-self.total_steps // self.curve_points)


def _split_arg(text: str) -> str:
    """A split name stays a name; a path (as load_split reads it) becomes absolute for any cwd."""
    looks_like_path = text.endswith(".csv") or os.sep in text or bool(os.altsep and os.altsep in text)
    return str(Path(text).resolve()) if looks_like_path else text


def _shlex(option: str, text: str) -> list[str]:
    try:
        return shlex.split(text)
    except ValueError as exc:
        raise ConfigError(f"--{option}: cannot split {text!r} like a shell line ({exc})") from None


def _check_no_flags(option: str, args: list[str], flags: tuple[str, ...], why: str) -> None:
    for arg in args:
        flag = arg.split("=", 1)[0]
        if flag in flags:
            raise ConfigError(f"--{option} may not contain {flag}: {why}")


def build_plan(config: SweepConfig) -> SweepPlan:
    """Validate ``config`` and resolve it into the cross product of runs; ConfigError says what is wrong."""
    for option in ("total_steps", "eval_episodes", "max_parallel"):
        check_positive_int(f"--{option.replace('_', '-')}", getattr(config, option))
    if not 0 <= config.curve_points <= config.total_steps:
        raise ConfigError(f"--curve-points must be in [0, --total-steps], got {config.curve_points}")
    if config.cpus_per_run is not None:
        check_positive_int("--cpus-per-run", config.cpus_per_run)
    check_number("--gpus-per-run", config.gpus_per_run, minimum=0.0, inclusive=True)
    if config.seeds and config.num_seeds is not None:
        raise ConfigError("give either --seeds or --num-seeds, not both")
    seeds = list(range(config.num_seeds)) if config.num_seeds is not None else list(config.seeds)
    if not seeds:
        raise ConfigError("no seeds: pass --seeds 0 1 2 or --num-seeds K (K >= 1)")
    if any(seed < 0 for seed in seeds) or len(set(seeds)) != len(seeds):
        raise ConfigError(f"--seeds must be distinct non-negative integers, got {seeds}")
    if not config.splits:
        raise ConfigError("no splits: pass --splits NAME_OR_CSV ...")
    if not config.curricula:
        raise ConfigError("no curricula: pass --curricula joint epopt:epsilon=0.2 rgc")

    train_args = _shlex("train-args", config.train_args)
    eval_args = _shlex("eval-args", config.eval_args)
    _check_no_flags("train-args", train_args, SWEEP_TRAIN_FLAGS, "the sweep sets it for each run")
    if config.curve_points:
        _check_no_flags(
            "train-args", train_args, CURVE_TRAIN_FLAGS, "--curve-points sets it (drop it, or use 0 points)"
        )
    for arg in train_args:
        prefix = arg.lstrip("-").split(".", 1)[0]
        if arg.startswith("--") and "." in arg and prefix.removeprefix("no-") in CURRICULA:
            raise ConfigError(
                f"--train-args may not contain {arg}: give curriculum options in the spec, "
                f"e.g. --curricula {prefix}:key=value"
            )
    _check_no_flags("eval-args", eval_args, SWEEP_EVAL_FLAGS, "the sweep sets it for each evaluation")

    splits: list[tuple[str, str]] = []
    for text in config.splits:
        try:
            split = load_split(text)
        except SonicRgcError as exc:
            raise ConfigError(f"--splits {text!r} does not load: {exc}") from None
        if config.curve_points and not split.test:  # refused now, not after a run's whole training
            raise ConfigError(
                f"--curve-points {config.curve_points} evaluates checkpoints on the test levels, but split "
                f"{split.name} has none; use --curve-points 0 for it (its runs are evaluated on their "
                "training levels)"
            )
        splits.append((_split_arg(text), split.name))
    curricula = [parse_curriculum(spec) for spec in config.curricula]

    runs = [
        RunSpec(run_name(stem, cur.label, seed), split, cur.name, cur.options, cur.label, seed)
        for split, stem in splits
        for cur in curricula
        for seed in seeds
    ]
    names = [run.name for run in runs]
    duplicated = sorted({name for name in names if names.count(name) > 1})
    if duplicated:
        raise ConfigError(
            f"the sweep would train these runs more than once: {duplicated}; remove the repeated split, "
            "curriculum or seed (splits are named by their file's stem)"
        )
    return SweepPlan(
        splits=[split for split, _ in splits],
        curricula=[cur.spec for cur in curricula],
        seeds=seeds,
        total_steps=config.total_steps,
        train_args=train_args,
        eval_episodes=config.eval_episodes,
        eval_args=eval_args,
        curve_points=config.curve_points,
        runs=runs,
    )


def plan_from_dict(data: dict[str, Any]) -> SweepPlan:
    """Rebuild a plan from ``sweep.json`` content."""
    try:
        return SweepPlan(**{**data, "runs": [RunSpec(**run) for run in data["runs"]]})
    except (KeyError, TypeError) as exc:
        raise ConfigError(f"{SWEEP_JSON} does not describe a sonic-rgc sweep ({exc})") from None
    except ConfigError as exc:
        raise ConfigError(f"{SWEEP_JSON}: {exc}") from None


def read_plan(sweep_dir: Path) -> SweepPlan | None:
    """The plan saved in ``sweep_dir``, or None when there is none yet."""
    root = Path(sweep_dir)
    path = root / SWEEP_JSON
    if root.exists() and not root.is_dir():
        raise PathError(f"sweep directory {root} exists and is not a folder (a file?); give a folder path")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        return None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(
            f"{path} is corrupt ({str(exc).splitlines()[0][:160]}); delete it to start the sweep over, "
            "or choose another sweep directory"
        ) from None
    except OSError as exc:
        raise PathError(f"cannot read {path}: {os_reason(exc)}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{path} holds a JSON {type(data).__name__}, not a sonic-rgc sweep plan")
    return plan_from_dict(data)


def changed_settings(old: SweepPlan, new: SweepPlan) -> list[str]:
    """The PLAN_SETTINGS in which ``new`` differs from ``old`` (runs that differ there are not comparable)."""
    old_dict, new_dict = old.to_dict(), new.to_dict()
    return [key for key in PLAN_SETTINGS if old_dict[key] != new_dict[key]]


def reconcile(saved: SweepPlan | None, plan: SweepPlan, sweep_dir: Path) -> SweepPlan:
    """The plan to run in ``sweep_dir``: ``plan`` when it continues or extends ``saved``, else an error.

    Same settings and every saved run that has started still in the plan (unchanged): continue,
    adding any new runs (more seeds, splits or curricula) and forgetting saved runs that never made a
    run directory (an extension stopped at once). Anything else would mix incomparable runs, so it is
    refused.
    """
    if saved is None:
        return plan
    changed = changed_settings(saved, plan)
    new_runs = {run.name: run for run in plan.runs}
    dropped = [
        run.name for run in saved.runs if new_runs.get(run.name) != run and run.root(sweep_dir).exists()
    ]
    if changed or dropped:
        what = f"settings {changed}" if changed else f"runs {dropped[:5]}{' ...' if len(dropped) > 5 else ''}"
        raise ConfigError(
            f"{sweep_dir / SWEEP_JSON} holds another sweep (its {what} differ from this command's); "
            "re-run it with the same options, or choose a new sweep directory (a sweep may only be "
            "extended with more splits, curricula or seeds)"
        )
    return plan


def merge_plans(stored: SweepPlan | None, plan: SweepPlan, where: Path) -> SweepPlan:
    """A results store's plan after ``plan`` runs on it: ``plan``'s runs, then the runs only ``stored``
    planned (so a command that runs part of a sweep leaves the rest visible; to drop planned runs
    from a store, delete its sweep.json and run the sweep's command). Refused, with a ConfigError,
    when the settings differ: the store holds another sweep's runs."""
    if stored is None:
        return plan
    changed = changed_settings(stored, plan)
    if changed:
        raise ConfigError(
            f"the results store {where} holds another sweep (its settings {changed} differ from this "
            "command's); give the store's own settings, or another --store"
        )
    names = {run.name for run in plan.runs}
    runs = [*plan.runs, *(run for run in stored.runs if run.name not in names)]
    return dataclasses.replace(
        plan,
        splits=list(dict.fromkeys([*plan.splits, *stored.splits])),
        curricula=list(dict.fromkeys([*plan.curricula, *stored.curricula])),
        seeds=sorted({*plan.seeds, *stored.seeds}),
        runs=runs,
    )


def write_plan(sweep_dir: Path, plan: SweepPlan) -> None:
    """Save the plan as ``sweep.json`` (atomically)."""
    atomic_write_json(Path(sweep_dir) / SWEEP_JSON, plan.to_dict())
