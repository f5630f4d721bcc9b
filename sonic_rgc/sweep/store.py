"""A sweep's results store: the small files of its finished runs, kept where they outlive the machine.

A sweep directory holds checkpoints and TensorBoard logs that are too large to keep; its results are
a few small files per run. With ``--store`` (a folder inside the repository, committed as the sweep
goes), every run that finishes is exported there: the plan (``sweep.json``) and, per run,
``config.json``, ``split.csv``, ``metadata.json``, ``episodes.csv``, ``curriculum.csv``, every
evaluation's episodes and levels files, and the DONE marker; then, last, its manifest
(``manifests/<run>.json``, :mod:`sonic_rgc.sweep.manifest`: each file's size and SHA-256, and the
run's identity: its split's levels, curriculum, seed, budget, train and evaluation arguments, and
the code's commit). Never checkpoints, TensorBoard events or the replay. The store has a sweep
directory's layout, so ``scripts/figure2.py STORE`` reads it as it reads a sweep. On a fresh machine
the same sweep command first restores the runs the store holds complete into the sweep directory
(they then count as done) and trains only the rest.

Because a restored run is never trained again, the store trusts no name. A run whose identity
differs from the plan's (another split with the same file stem, another curriculum, seed or budget)
is refused before anything is written; a run whose files do not match its manifest (truncated,
edited, missing) is not restored: it is trained again and exported over the damaged copy, with one
line saying why. A run stored before manifests existed is checked for what can still be checked
(every file there, every JSON and CSV file whole, its config and split those of the plan) and
restored as *unverified*; ``python -m sonic_rgc.sweep.upgrade STORE`` checks the same and
writes the manifests. Nothing is read or written through a symbolic link inside a store, a restore
replaces a local run folder only under ``--force``'s rule (nothing in it but the harness's files),
and one process at a time writes a store (its :class:`~sonic_rgc.fsutil.DirLock`), which first
removes what an interrupted export left.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Iterable
from pathlib import Path, PurePosixPath
from typing import Any

from sonic_rgc.errors import ConfigError, PathError, SonicRgcError
from sonic_rgc.fsutil import LOCK_FILE, DirLock, atomic_write_with, ensure_dir, partial_writes
from sonic_rgc.levels import SPLIT_COLUMNS, load_split, split_csv_text
from sonic_rgc.rundir import (
    CURRICULUM_COLUMNS,
    EPISODE_COLUMNS,
    EVAL_LEVEL_COLUMNS,
    EVAL_LEVELS_CSV,
    EVAL_LEVELS_JSON,
    LEGACY_EPISODE_COLUMNS,
    RUNS,
    SWEEP_LOG,
    EvalDir,
    RunDir,
    foreign_entries,
)
from sonic_rgc.sweep.manifest import (
    MANIFESTS,
    DamagedRunError,
    Manifest,
    check_csv,
    check_json,
    check_no_link,
    identity_difference,
    read_manifest,
    read_plain,
    read_verified,
    refuse_links,
    remove_partial_writes,
    sha256,
    write_manifest,
)
from sonic_rgc.sweep.spec import SWEEP_JSON, RunSpec, SweepPlan, merge_plans, read_plan, write_plan

_LAYOUT = RunDir(Path())
"""A run directory's file names, relative to its folder."""


def _eval_files(evaluation: EvalDir) -> list[Path]:
    return [evaluation.episodes_csv, evaluation.episodes_json, evaluation.levels_csv, evaluation.levels_json]


def small_files(run: RunDir) -> list[Path]:
    """The files of a finished run that the store keeps, those present, DONE last."""
    files = [run.config, run.split, run.metadata, run.episodes, run.curriculum]
    evaluations = [run.final_evaluation(s) for s in run.final_level_sets()]
    evaluations += [evaluation for _, evaluation in run.curve_evaluations()]
    for evaluation in evaluations:
        files += _eval_files(evaluation)
    return [path for path in [*files, run.done_marker] if path.is_file()]


def is_complete(run: RunDir) -> bool:
    """Whether ``run`` finished training and has its final evaluation on every level set."""
    return run.is_done() and all(run.final_evaluation(s).is_done() for s in run.final_level_sets())


def _required(run: RunDir) -> list[str]:
    """What a finished run must hold: its config, split, metadata, episode records, DONE, and each final
    evaluation's levels files (relative paths)."""
    paths = [run.config, run.split, run.metadata, run.episodes, run.done_marker]
    for level_set in run.final_level_sets():
        evaluation = run.final_evaluation(level_set)
        paths += [evaluation.levels_csv, evaluation.levels_json]
    return [path.relative_to(run.root).as_posix() for path in paths]


def _read_run(run: RunDir, what: str) -> dict[str, bytes]:
    """A finished run's small files (relative path -> bytes, DONE last), each checked whole: every
    required file there, every JSON file parsing, every CSV file with its header and no row cut
    short. A DamagedRunError says what is wrong."""
    names = [path.relative_to(run.root).as_posix() for path in small_files(run)]
    missing = [name for name in _required(run) if name not in names]
    if missing:
        raise DamagedRunError(f"{what}: {', '.join(missing)} {'is' if len(missing) == 1 else 'are'} missing")
    files = {name: read_plain(run.root, name, what) for name in names}
    _check_content(files, what)
    return files


def _check_content(files: dict[str, bytes], what: str) -> None:
    """Parse every file of a run's store copy (see :func:`_read_run`): the CSV files with their headers."""
    columns = {
        _LAYOUT.split.as_posix(): SPLIT_COLUMNS,
        _LAYOUT.curriculum.as_posix(): CURRICULUM_COLUMNS,
    }
    for name, data in files.items():
        file = PurePosixPath(name).name
        if name == _LAYOUT.episodes.as_posix():
            check_csv(name, data, what, EPISODE_COLUMNS, older_headers=(LEGACY_EPISODE_COLUMNS,))
        elif name in columns:
            check_csv(name, data, what, columns[name])
        elif file == EVAL_LEVELS_CSV:
            check_csv(name, data, what, EVAL_LEVEL_COLUMNS)
        elif file.endswith(".csv"):
            check_csv(name, data, what)
        elif file.endswith(".json"):
            check_json(name, data, what)


def _split_rows(split: str) -> list[list[str]]:
    """The planned split's levels as the trainer writes them into ``split.csv``, header dropped."""
    return [line.split(",") for line in split_csv_text(load_split(split)).splitlines()[1:]]


def split_sha256(rows: Iterable[Iterable[str]]) -> str:
    """The hash of a split's levels: SHA-256 of ``split.csv`` as the trainer writes it (header, then
    one ``game,state,set`` line per level), so two split files with the same stem but other levels
    hash differently and the same levels hash the same wherever the file lives."""
    lines = [",".join(SPLIT_COLUMNS), *(",".join(row) for row in rows)]
    return sha256(("\n".join(lines) + "\n").encode("utf-8"))


def _commit(files: dict[str, bytes]) -> str | None:
    """The code's commit from a run's metadata.json (None when it does not say)."""
    metadata = json.loads(files[_LAYOUT.metadata.as_posix()])
    git = metadata.get("git") if isinstance(metadata, dict) else None
    return git.get("commit") if isinstance(git, dict) else None


def _normalised(value: Any) -> Any:
    """``value`` as JSON reads it back (tuples as lists), to compare with a config file's."""
    return json.loads(json.dumps(value))


def config_difference(files: dict[str, bytes], spec: RunSpec, plan: SweepPlan) -> str | None:
    """How a run's own files contradict the plan's run, as a phrase, or None: its config's curriculum,
    options, seed and budget, the train arguments its metadata's command ends with, and the episodes
    per level of its evaluations. (What a run stored without a manifest can still prove.)"""
    config = json.loads(files[_LAYOUT.config.as_posix()])
    if not isinstance(config, dict):
        return "its config.json is not a run's config"
    options = config.get("curriculum_options")
    options = options if isinstance(options, dict) else {}
    checks = [("curriculum", config.get("curriculum"), spec.curriculum)]
    checks += [(f"curriculum option {k}", options.get(k), v) for k, v in _normalised(spec.options).items()]
    checks += [
        ("seed", config.get("seed"), spec.seed),
        ("total_steps", config.get("total_steps"), plan.total_steps),
    ]
    metadata = json.loads(files[_LAYOUT.metadata.as_posix()])
    command = metadata.get("command") if isinstance(metadata, dict) else None
    if isinstance(command, list) and plan.train_args:
        tail = command[-len(plan.train_args) :]
        checks.append(("train command's last arguments", tail, plan.train_args))
    for name, data in files.items():
        summary = json.loads(data) if PurePosixPath(name).name == EVAL_LEVELS_JSON else None
        if isinstance(summary, dict) and "episodes_per_level" in summary:
            where = PurePosixPath(name).parent.name
            checks.append((f"{where} episodes per level", summary["episodes_per_level"], plan.eval_episodes))
    for what, found, planned in checks:
        if found != planned:
            return f"its {what} is {found!r}, the plan's {planned!r}"
    return None


class ResultsStore:
    """The store of one sweep (see the module docstring)."""

    def __init__(self, root: Path) -> None:
        self.root = Path(root)
        self._lock = DirLock(self.root, "results store")
        self._split_hashes: dict[str, str] = {}

    def run(self, spec: RunSpec) -> RunDir:
        """Where the store keeps ``spec``'s run."""
        return RunDir(self.root / RUNS / spec.name)

    def manifest_path(self, spec: RunSpec) -> Path:
        """Where the store keeps ``spec``'s manifest."""
        return self.root / MANIFESTS / f"{spec.name}.json"

    def _what(self, spec: RunSpec) -> str:
        """How messages name the store's copy of a run."""
        return f"{RUNS}/{spec.name}"

    def lock(self) -> DirLock:
        """The store's lock (creating the store's folder): hold it while writing the store, so that
        two sweeps exporting to one store cannot interleave their writes of its sweep.json and runs."""
        ensure_dir(self.root, "results store")
        return self._lock

    def _check_writing(self) -> None:
        if not self._lock.held:
            raise RuntimeError(f"write the results store {self.root} under its lock (with store.lock(): ...)")

    # -- identity ---------------------------------------------------------------------------------

    def planned_identity(self, spec: RunSpec, plan: SweepPlan) -> dict[str, Any]:
        """What ``spec``'s run must be, as its manifest records it (the commit aside)."""
        if spec.split not in self._split_hashes:
            self._split_hashes[spec.split] = split_sha256(_split_rows(spec.split))
        return {
            "name": spec.name,
            "split_levels_sha256": self._split_hashes[spec.split],
            "curriculum": spec.spec().spec,
            "seed": spec.seed,
            "total_steps": plan.total_steps,
            "train_args": list(plan.train_args),
            "eval_episodes": plan.eval_episodes,
            "eval_args": list(plan.eval_args),
            "curve_points": plan.curve_points,
        }

    def _identity(self, files: dict[str, bytes], spec: RunSpec, plan: SweepPlan) -> dict[str, Any]:
        """The identity a run's manifest records: the plan's run, with its split's hash taken from the
        run's own split.csv and the commit from its metadata (so a mismatch with the plan shows)."""
        rows = check_csv(_LAYOUT.split.as_posix(), files[_LAYOUT.split.as_posix()], spec.name, SPLIT_COLUMNS)
        identity = {**self.planned_identity(spec, plan), "split_levels_sha256": split_sha256(rows)}
        return {**identity, "commit": _commit(files)}

    def _difference(self, files: dict[str, bytes], spec: RunSpec, plan: SweepPlan) -> str | None:
        """How a run's own files (those of a store copy without a manifest, or of a run to export)
        differ from the plan's run: its split's levels, then its config (:func:`config_difference`)."""
        split = identity_difference(self._identity(files, spec, plan), self.planned_identity(spec, plan))
        return split if split is not None else config_difference(files, spec, plan)

    def _identity_problem(self, spec: RunSpec, plan: SweepPlan) -> str | None:
        """How the run the store holds under ``spec``'s name differs from ``spec``, or None (also when
        there is none, or its files are too damaged to say: that copy is retrained, not refused)."""
        try:
            manifest = read_manifest(self.manifest_path(spec))
            if manifest is not None:
                return identity_difference(manifest.identity, self.planned_identity(spec, plan))
            stored = self.run(spec)
            names = [_LAYOUT.config, _LAYOUT.split, _LAYOUT.metadata]
            if not all((stored.root / name).is_file() for name in names):
                return None
            files = {
                name.as_posix(): read_plain(stored.root, name.as_posix(), self._what(spec)) for name in names
            }
            for name in (_LAYOUT.config, _LAYOUT.metadata):
                check_json(name.as_posix(), files[name.as_posix()], self._what(spec))
            files.update(self._levels_jsons(stored, spec))
            return self._difference(files, spec, plan)
        except DamagedRunError:
            return None

    def _levels_jsons(self, stored: RunDir, spec: RunSpec) -> dict[str, bytes]:
        """The stored run's evaluations' levels.json files that parse (they say the episodes per level)."""
        found = {}
        evaluations = [stored.final_evaluation(s) for s in stored.final_level_sets()]
        for evaluation in [*evaluations, *(e for _, e in stored.curve_evaluations())]:
            name = evaluation.levels_json.relative_to(stored.root).as_posix()
            if evaluation.levels_json.is_file():
                data = read_plain(stored.root, name, self._what(spec))
                check_json(name, data, self._what(spec))
                found[name] = data
        return found

    def check_identities(self, plan: SweepPlan) -> None:
        """A ConfigError, before anything is written, when the store holds a run under the name of one
        of ``plan``'s that is another run (another split's levels, curriculum, seed or settings)."""
        for spec in plan.runs:
            self._refuse_another_run(spec, plan)

    def _refuse_another_run(self, spec: RunSpec, plan: SweepPlan) -> None:
        problem = self._identity_problem(spec, plan)
        if problem is not None:
            raise ConfigError(
                f"the results store {self.root} holds another run named {spec.name} ({problem}); give "
                f"another --store, or delete {self.run(spec).root} and {self.manifest_path(spec)} to "
                "train it again"
            )

    # -- the plan ---------------------------------------------------------------------------------

    def merged_plan(self, plan: SweepPlan) -> SweepPlan:
        """The store's plan once ``plan`` is saved to it (see :func:`merge_plans`); a ConfigError
        when the store holds another sweep's runs (other settings, or runs of the same names that
        are other runs: :meth:`check_identities`)."""
        merged = merge_plans(read_plan(self.root), plan, self.root)
        self.check_identities(plan)
        return merged

    def save_plan(self, plan: SweepPlan) -> None:
        """Save ``plan`` into the store, merged with the runs it planned before (so the store can be
        read like a sweep, and a command that runs part of it hides none of its runs)."""
        self._check_writing()
        write_plan(self.root, self.merged_plan(plan))

    # -- reading a stored run -----------------------------------------------------------------------

    def _stored_files(self, spec: RunSpec) -> tuple[dict[str, bytes], bool] | None:
        """The files of the run the store holds complete under ``spec``'s name and whether its manifest
        vouched for them; None when it holds none complete; a DamagedRunError when the copy cannot be
        trusted. Its identity is :meth:`_identity_problem`'s."""
        manifest = read_manifest(self.manifest_path(spec))
        stored = self.run(spec)
        if stored.root.is_symlink():
            check_no_link(self.root, f"{RUNS}/{spec.name}", self._what(spec))
        if manifest is not None:
            files = read_verified(stored.root, manifest, self._what(spec))
            missing = [name for name in _required(stored) if name not in files]
            if missing:
                raise DamagedRunError(f"{self._what(spec)}: its manifest lists no {missing[0]}")
            present = sorted(
                p.relative_to(stored.root).as_posix() for p in stored.root.rglob("*") if p.is_file()
            )
            extra = [name for name in present if name not in files]
            if extra:  # results readers would read it (a stale learning-curve point, say)
                raise DamagedRunError(f"{self._what(spec)}: {extra[0]} is not in its manifest")
            return files, True
        if not is_complete(stored):
            return None
        return _read_run(stored, self._what(spec)), False

    def holds(self, spec: RunSpec) -> bool:
        """Whether the store holds ``spec``'s run complete and whole (a sweep would restore it, not
        train it)."""
        try:
            return self._stored_files(spec) is not None
        except (DamagedRunError, PathError):
            return False

    # -- restore ------------------------------------------------------------------------------------

    def restore(self, sweep_dir: Path, spec: RunSpec, plan: SweepPlan) -> str | None:
        """Copy the run the store holds complete into the sweep directory, where none is finished; the
        line to print: restored (verified by its manifest, or unverified), or why the store's copy is
        not used (the run is then trained again). None when there was nothing to do.

        A local run folder is replaced only when it holds nothing but the harness's files (as
        ``--force`` does, and under the run's lock); a foreign file in it or a link in its place is a
        PathError, and a stored run of another identity a ConfigError (:meth:`check_identities`)."""
        local = RunDir(spec.root(sweep_dir))
        if is_complete(local):
            return None
        self._refuse_another_run(spec, plan)
        try:
            stored = self._stored_files(spec)
        except DamagedRunError as exc:
            return f"{spec.name}: not restored from the store ({exc}); it is trained again"
        if stored is None:
            return None
        if local.root.is_symlink():
            raise PathError(
                f"cannot restore {spec.name} from the results store: its run folder {local.root} is a "
                f"symbolic link (to {local.root.readlink()}), which a restore does not write through; "
                "replace the link with a folder, or remove it"
            )
        files, verified = stored
        _replace(local, spec.name, files)
        if verified:
            return f"{spec.name}: restored from the store {self.root} (checked against its manifest)"
        return (
            f"{spec.name}: restored from the store {self.root}, unverified: it was stored before manifests "
            "(its files are whole and its config and split the plan's; `python -m sonic_rgc.sweep.upgrade "
            f"{self.root}` writes its manifest)"
        )

    # -- writing the store --------------------------------------------------------------------------

    def prepare(self, sweep_dir: Path, plan: SweepPlan) -> list[str]:
        """Everything a sweep does with its store before launching, under the store's lock: refuse a
        store with symbolic links in it, remove what interrupted exports left (naming them), save the
        plan, restore the runs it holds. The lines to print."""
        self._check_writing()
        lines = self._clean()
        self.save_plan(plan)
        lines += [line for line in (self.restore(sweep_dir, spec, plan) for spec in plan.runs) if line]
        return lines

    def _clean(self) -> list[str]:
        """Refuse links in the store; remove the temporary files interrupted writes left in its plan,
        runs and manifests, with a line for each run (or folder) they were found in."""
        refuse_links(self.root, f"results store {self.root}")
        removed = [
            path
            for folder in (self.root / RUNS, self.root / MANIFESTS)
            for path in remove_partial_writes(folder)
        ]
        for path in partial_writes(self.root):
            path.unlink()
            removed.append(path)
        by_run: dict[str, list[str]] = {}
        for path in removed:
            relative = path.relative_to(self.root)
            if relative.parts[0] == RUNS and len(relative.parts) > 2:
                where = relative.parts[1]
            elif relative.parts[0] == MANIFESTS:
                where = path.name[1:].split(".json.", 1)[0]
            else:
                where = f"the store's {SWEEP_JSON}"
            by_run.setdefault(where, []).append(relative.as_posix())
        return [
            f"{where}: an export to the store {self.root} was interrupted (it left {', '.join(paths[:2])}"
            f"{' ...' if len(paths) > 2 else ''}); removed its temporary files: the stored copy is used only "
            "if it checks out whole, and a finished run is exported again"
            for where, paths in by_run.items()
        ]

    def export(self, sweep_dir: Path, spec: RunSpec, plan: SweepPlan) -> bool:
        """Copy a finished run's small files into the store, then its manifest; False when the run is
        not finished. A run whose files are damaged or contradict the plan is refused (PathError,
        ConfigError), as is a store copy holding foreign files or links; a store copy already equal to
        this one is left untouched."""
        self._check_writing()
        local = RunDir(spec.root(sweep_dir))
        if not is_complete(local):
            return False
        what = f"{spec.name} in {sweep_dir}"
        try:
            files = _read_run(local, what)
        except DamagedRunError as exc:
            raise PathError(f"not exporting to the results store {self.root}: {exc}") from None
        difference = self._difference(files, spec, plan)
        if difference is not None:
            raise ConfigError(f"not exporting {what} to the results store {self.root}: {difference}")
        manifest = Manifest.seal(self._identity(files, spec, plan), files)
        try:
            if read_manifest(self.manifest_path(spec)) == manifest and self._stored_files(spec) is not None:
                return True
        except DamagedRunError:
            pass
        self._write_run(spec, files)
        check_no_link(self.root, f"{MANIFESTS}/{spec.name}.json", f"results store {self.root}")
        write_manifest(self.manifest_path(spec), manifest)
        return True

    def _write_run(self, spec: RunSpec, files: dict[str, bytes]) -> None:
        """Bring the store's copy of ``spec``'s run to exactly ``files``: DONE removed first (so an
        interruption leaves it incomplete), changed files written, files no longer in the run removed,
        DONE written last. Only the harness's files are ever removed."""
        target = self.run(spec)
        what = f"results store {self.root}"
        check_no_link(self.root, f"{RUNS}/{spec.name}", what)
        if target.root.is_dir():
            foreign = foreign_entries(target.root)
            if foreign:
                raise PathError(
                    f"not exporting {spec.name}: the store's copy {target.root} holds "
                    f"{foreign[0].relative_to(target.root)}, which no export writes; move it away"
                )
        done = _LAYOUT.done_marker.as_posix()
        current = {name: _read_or_none(target.root, name) for name in files}
        changed = current != files
        if changed:
            target.done_marker.unlink(missing_ok=True)
        for name, data in files.items():
            if name != done and current[name] != data:
                _write(self.root, f"{RUNS}/{spec.name}/{name}", data, what)
        if target.root.is_dir():
            for path in sorted(target.root.rglob("*"), reverse=True):
                name = path.relative_to(target.root).as_posix()
                if path.is_file() and name not in files:
                    path.unlink()
                elif path.is_dir() and not any(path.iterdir()):
                    path.rmdir()
        if changed:
            _write(self.root, f"{RUNS}/{spec.name}/{done}", files[done], what)

    # -- upgrading a store written before manifests ---------------------------------------------------

    def upgrade(self) -> tuple[list[str], int]:
        """Write the manifest of every complete run the store holds without one, after checking what
        can be checked (its files whole, its config and split those of the store's own plan), under
        the store's lock. The lines to print and how many complete runs could not be sealed."""
        self._check_writing()
        plan = read_plan(self.root)
        if plan is None:
            raise PathError(f"{self.root} has no {SWEEP_JSON}: it is not a results store of a sweep")
        lines = self._clean()
        counts = {"sealed": 0, "verified": 0, "incomplete": 0}
        failed = 0
        for spec in plan.runs:
            if not self.run(spec).root.exists():
                continue
            try:
                outcome = self._upgrade_run(spec, plan)
            except SonicRgcError as exc:  # a damaged copy, a split that does not load here...
                outcome = f"{spec.name}: not sealed ({exc})"
            if outcome in counts:
                counts[outcome] += 1
            else:
                lines.append(outcome)
                failed += 1
        planned = {spec.name for spec in plan.runs}
        runs = self.root / RUNS
        for extra in sorted(p.name for p in runs.iterdir() if p.name not in planned) if runs.is_dir() else []:
            lines.append(f"{extra}: not sealed (runs/{extra} is not a run of the store's {SWEEP_JSON})")
            failed += 1
        lines.append(
            f"{self.root}: {counts['sealed']} runs sealed now, {counts['verified']} already sealed and "
            f"checked, {counts['incomplete']} incomplete (sealed when exported), {failed} not sealed"
        )
        return lines, failed

    def _upgrade_run(self, spec: RunSpec, plan: SweepPlan) -> str:
        """``sealed``, ``verified`` or ``incomplete``, else the line saying why it is not sealed."""
        problem = self._identity_problem(spec, plan)
        if problem is not None:
            return f"{spec.name}: not sealed (it is another run than the store's plan names: {problem})"
        manifest = read_manifest(self.manifest_path(spec))
        stored = self._stored_files(spec)
        if stored is None:
            return "incomplete"
        if manifest is not None:
            return "verified"
        files, _ = stored
        difference = self._difference(files, spec, plan)
        if difference is not None:
            return f"{spec.name}: not sealed ({difference})"
        write_manifest(self.manifest_path(spec), Manifest.seal(self._identity(files, spec, plan), files))
        return "sealed"


def _read_or_none(root: Path, name: str) -> bytes | None:
    try:
        return read_plain(root, name, "")
    except DamagedRunError:
        return None


def _write(root: Path, relative: str, data: bytes, what: str) -> None:
    """Write ``root / relative`` atomically, creating its folders, never through a link under ``root``."""
    path = check_no_link(root, relative, what)
    ensure_dir(path.parent, what)
    atomic_write_with(path, lambda out: out.write(data))


def _replace(local: RunDir, name: str, files: dict[str, bytes]) -> None:
    """Put ``files`` into the local run folder under its lock: a folder holding anything the harness
    never writes is refused, naming it (``--force``'s rule: a user's file is never deleted); else the
    run's files are removed (the lock and the sweep's log stay) and the stored ones written, DONE last."""
    ensure_dir(local.root, "run directory")
    with local.lock():
        foreign = foreign_entries(local.root)
        if foreign:
            raise PathError(
                f"refusing to restore {name} from the results store over {local.root}: it holds "
                f"{foreign[0].relative_to(local.root)}, which the harness never writes; move it away or "
                "delete the folder yourself, then run the command again"
            )
        for entry in local.root.iterdir():
            if entry.name in (LOCK_FILE, SWEEP_LOG):
                continue
            if entry.is_dir():
                shutil.rmtree(entry)
            else:
                entry.unlink()
        for relative, data in files.items():
            _write(local.root, relative, data, f"run directory {local.root}")
