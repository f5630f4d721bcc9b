"""Held-out evaluation: a trained agent on a set of levels, with the contest's scoring.

``evaluate(source, levels=..., episodes_per_level=...)`` loads the agent from a run directory (its
final or newest checkpoint) or a checkpoint file, plays ``episodes_per_level`` episodes on
each level across parallel workers (lockstep, so a seed gives the same results for the same number
of workers), and writes per-episode and per-level results as CSV and JSON, plus optional GIFs of the
agent's view of one episode per level.
"""

from __future__ import annotations

import collections
import csv
import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rainbow.agent import RainbowAgent
from sonic_rgc.envs import EnvFactory
from sonic_rgc.envs.vector import EnvWorkers
from sonic_rgc.errors import CheckpointError, ConfigError, check_choice, check_positive_int
from sonic_rgc.fsutil import atomic_open, atomic_write_json, ensure_dir
from sonic_rgc.levels import Level, is_ale_game, load_split
from sonic_rgc.rundir import EvalDir, RunDir
from sonic_rgc.train.checkpoint import load_checkpoint
from sonic_rgc.train.config import POLICIES, TrainConfig, observation_shape, run_action_count

LEVEL_SETS = ("train", "test", "all")
EVAL_POLICIES = (*POLICIES, "random")
"""The agent's policies (see POLICIES) and ``random``: uniformly random actions under the run's own
preprocessing and episode rules, the baseline a trained agent must beat (seeded by the evaluation seed)."""
COMPLETION_RETURN = 8999.0
"""A contest return this high means the level was finished: progress to the end is worth 9,000."""


def completed(level: Level, game_return: float) -> bool:
    """Whether an episode's return says the level was finished (Sonic's acts; an Atari game has no
    end to reach, so its episodes never count as completed)."""
    return not is_ale_game(level.game) and game_return >= COMPLETION_RETURN


@dataclass(frozen=True)
class EpisodeResult:
    """One evaluation episode."""

    level: str
    set: str
    episode: int
    contest_return: float
    length_steps: int
    completed: bool


@dataclass(frozen=True)
class LevelResult:
    """The episodes of one level, summarised: a row of ``levels.csv``, whose columns the results code
    reads as :data:`sonic_rgc.rundir.EVAL_LEVEL_COLUMNS` (a test keeps the two equal)."""

    level: str
    set: str
    episodes: int
    mean_return: float
    std_return: float
    min_return: float
    max_return: float
    completion_rate: float
    mean_length_steps: float


def resolve_checkpoint(source: Path) -> tuple[Path, RunDir | None]:
    """A checkpoint file and its run directory from a run directory or a checkpoint path."""
    source = Path(source)
    if source.is_dir():
        run = RunDir(source)
        run.read_config()
        latest = run.latest_checkpoint()
        if latest is None:
            raise CheckpointError(f"run directory {source} has no checkpoint yet; train it first")
        return latest, run
    if source.is_file():
        run = RunDir(source.parent.parent)
        return source, run if run.config.exists() else None
    raise CheckpointError(
        f"{source} does not exist (give a run directory or a checkpoint file, RUN_DIR/checkpoints/*.pt)"
    )


def load_agent(
    checkpoint_path: Path, device: str = "auto", split_source: Path | str | None = None
) -> tuple[RainbowAgent, TrainConfig]:
    """The agent stored in a checkpoint, on ``device``, and the run's config (``split_source``: the
    run's split file, which sets the action count; default the config's split)."""
    data = load_checkpoint(checkpoint_path)
    try:
        config = TrainConfig.from_dict(data["config"])
        split = load_split(split_source) if split_source is not None else None
        agent = RainbowAgent(
            config.rainbow,
            run_action_count(config, split),
            observation_shape(config.env),
            device=device,
            seed=config.seed,
        )
        agent.load_state_dict({k: v for k, v in data["agent"].items() if k != "replay"})
    except (KeyError, TypeError, RuntimeError) as exc:
        raise CheckpointError(f"checkpoint {checkpoint_path} does not hold a usable agent ({exc!r})") from exc
    return agent, config


def select_levels(selection: str | Sequence[str], split_source: Path | str) -> list[tuple[Level, str]]:
    """(level, set name) pairs: ``train``, ``test`` or ``all`` of the split, or explicit level names."""
    if isinstance(selection, str) and selection in LEVEL_SETS:
        split = load_split(split_source)
        chosen = []
        if selection in ("train", "all"):
            chosen += [(lvl, "train") for lvl in split.train]
        if selection in ("test", "all"):
            chosen += [(lvl, "test") for lvl in split.test]
        if not chosen:
            raise ConfigError(
                f"--levels {selection}: the run's split {split.name} ({split_source}) has no {selection} "
                "levels (no row with set=test); evaluate --levels train, or name levels with "
                "--levels GAME/STATE ..."
            )
        return chosen
    names = [selection] if isinstance(selection, str) else list(selection)
    if not names:
        raise ConfigError("--levels: give train, test, all, or one or more GAME/STATE level names")
    split = load_split(split_source)
    sets = {lvl: "train" for lvl in split.train} | {lvl: "test" for lvl in split.test}
    levels = [Level.parse(name) for name in names]
    return [(lvl, sets.get(lvl, "other")) for lvl in levels]


def run_episodes(
    agent: RainbowAgent,
    factory: EnvFactory,
    jobs: list[tuple[Level, str, int]],
    *,
    num_envs: int,
    seed: int,
    record_first: bool = False,
    policy: str = "greedy",
) -> tuple[list[EpisodeResult], dict[str, list[np.ndarray]]]:
    """Play ``jobs`` (level, set, episode index) with ``policy`` (EVAL_POLICIES) on ``num_envs`` workers."""
    random_actions = np.random.default_rng(seed) if policy == "random" else None
    queue = collections.deque(jobs)
    results: list[EpisodeResult] = []
    frames: dict[str, list[np.ndarray]] = {}
    slots: list[tuple[Level, str, int] | None] = [None] * num_envs
    obs: dict[int, np.ndarray] = {}
    recording: dict[int, str] = {}
    with EnvWorkers(factory, num_envs, seed) as workers:
        while queue or any(s is not None for s in slots):
            assignments = {}
            for i in range(num_envs):
                if slots[i] is None and queue:
                    slots[i] = queue.popleft()
                    assignments[i] = slots[i][0]
            if assignments:
                obs.update(workers.reset(assignments))
                for i in assignments:
                    name = str(slots[i][0])
                    if record_first and slots[i][2] == 0:
                        recording[i] = name
                        frames[name] = [obs[i][-1].copy()]
            busy = [i for i in range(num_envs) if slots[i] is not None]
            if random_actions is not None:
                actions = random_actions.integers(agent.num_actions, size=len(busy))
            else:
                actions = agent.act(np.stack([obs[i] for i in busy]), greedy=policy == "greedy")
            step = workers.step({i: int(a) for i, a in zip(busy, actions, strict=True)})
            for i in busy:
                result = step[i]
                if result.failed:
                    queue.appendleft(slots[i])
                    slots[i] = None
                    recording.pop(i, None)
                    continue
                obs[i] = result.obs
                if i in recording:
                    frames[recording[i]].append(result.obs[-1].copy())
                if result.done:
                    level, set_name, index = slots[i]
                    stats = result.info.get("episode", {})
                    results.append(
                        EpisodeResult(
                            level=str(level),
                            set=set_name,
                            episode=index,
                            contest_return=float(stats.get("return", 0.0)),
                            length_steps=int(stats.get("length", 0)),
                            completed=completed(level, float(stats.get("return", 0.0))),
                        )
                    )
                    slots[i] = None
                    recording.pop(i, None)
    results.sort(key=lambda r: (r.set, r.level, r.episode))
    return results, frames


def summarise(results: list[EpisodeResult]) -> list[LevelResult]:
    """Per-level statistics of the episode results."""
    by_level: dict[tuple[str, str], list[EpisodeResult]] = collections.defaultdict(list)
    for r in results:
        by_level[(r.set, r.level)].append(r)
    summary = []
    for (set_name, level), rows in sorted(by_level.items()):
        returns = np.array([r.contest_return for r in rows])
        summary.append(
            LevelResult(
                level=level,
                set=set_name,
                episodes=len(rows),
                mean_return=float(returns.mean()),
                std_return=float(returns.std()),
                min_return=float(returns.min()),
                max_return=float(returns.max()),
                completion_rate=float(np.mean([r.completed for r in rows])),
                mean_length_steps=float(np.mean([r.length_steps for r in rows])),
            )
        )
    return summary


def _write_csv(path: Path, rows: list) -> None:
    columns = [f.name for f in dataclasses.fields(rows[0])] if rows else []
    with atomic_open(path, "w") as fh:
        writer = csv.writer(fh, lineterminator="\n")
        writer.writerow(columns)
        for row in rows:
            writer.writerow([getattr(row, c) for c in columns])


def _write_gif(path: Path, frames: list[np.ndarray]) -> None:
    import imageio.v3 as iio

    scaled = [np.kron(f, np.ones((2, 2), dtype=np.uint8)) for f in frames[::2]]
    with atomic_open(path, "wb") as fh:
        iio.imwrite(fh, np.stack(scaled), extension=".gif", duration=1000 / 30, loop=0)


@dataclass(frozen=True)
class Evaluation:
    """Where the results went and what they were."""

    out_dir: Path
    episodes: list[EpisodeResult]
    levels: list[LevelResult]


def evaluate(
    source: Path,
    *,
    levels: str | Sequence[str] = "test",
    episodes_per_level: int = 10,
    seed: int = 1_000_003,
    num_envs: int = 2,
    device: str = "auto",
    backend: str | None = None,
    out_dir: Path | None = None,
    video: bool = False,
    time_limit_steps: int | None = None,
    policy: str = "greedy",
) -> Evaluation:
    """Evaluate the agent of ``source`` (run directory or checkpoint) and write its results.

    ``time_limit_steps`` overrides the run's episode time limit (default: the run's, 4,500 agent
    steps, as the contest scored); shorter limits are for quick looks, not for reported results."""
    check_positive_int("--episodes", episodes_per_level)
    check_positive_int("--num-envs", num_envs)
    check_choice("--policy", policy, EVAL_POLICIES)
    checkpoint, run = resolve_checkpoint(source)
    if out_dir is None:  # a checkpoint outside a run directory gets the same eval/ folder beside it
        base = run if run is not None else RunDir(checkpoint.parent)
        out_dir = base.evaluation(checkpoint.stem, levels if isinstance(levels, str) else "custom").root
    out = EvalDir(ensure_dir(out_dir, "--out-dir"))  # before the episodes are played, not after
    agent, config = load_agent(checkpoint, device, run.split if run is not None else None)
    agent.seed_acting(seed)
    split_source = run.split if run is not None else config.split
    chosen = select_levels(levels, split_source)
    env_options = config.env
    if time_limit_steps is not None:
        env_options = dataclasses.replace(env_options, time_limit_steps=time_limit_steps)
    factory = EnvFactory(backend=backend or config.backend, options=env_options)
    jobs = [(lvl, set_name, e) for lvl, set_name in chosen for e in range(episodes_per_level)]
    results, frames = run_episodes(
        agent, factory, jobs, num_envs=min(num_envs, len(jobs)), seed=seed, record_first=video, policy=policy
    )
    summary = summarise(results)
    _write_csv(out.episodes_csv, results)
    _write_csv(out.levels_csv, summary)
    meta = {
        "checkpoint": str(checkpoint),
        "backend": backend or config.backend,
        "seed": seed,
        "num_envs": num_envs,
        "episodes_per_level": episodes_per_level,
        "time_limit_steps": env_options.time_limit_steps,
        "policy": policy,
        "levels": levels if isinstance(levels, str) else list(levels),
    }
    atomic_write_json(out.episodes_json, {**meta, "episodes": [dataclasses.asdict(r) for r in results]})
    atomic_write_json(out.levels_json, {**meta, "levels": [dataclasses.asdict(r) for r in summary]})
    for name, level_frames in frames.items():
        _write_gif(out.gif(Level.parse(name).state), level_frames)
    return Evaluation(out.root, results, summary)
