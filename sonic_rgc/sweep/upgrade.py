"""``python -m sonic_rgc.sweep.upgrade STORE [STORE ...]``: seal the runs a results store holds from
before manifests existed.

A store written before :mod:`sonic_rgc.sweep.manifest` keeps working (its runs are restored as
unverified after the checks that need no manifest); this command makes them verified: it checks each
complete run without a manifest (every file there and whole; for a sweep's store, its config and split
those of the store's ``sweep.json``; for the controls track's, its config that of its folder) and then
writes its manifest, under the store's lock. Runs that already have one are checked against it. A run
that fails is named, one line each, and left without a manifest; the exit status is then 1.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import tyro

from sonic_rgc.errors import PathError
from sonic_rgc.rundir import RUNS
from sonic_rgc.sweep.spec import SWEEP_JSON
from sonic_rgc.sweep.store import ResultsStore


def upgrade(store: Path) -> tuple[list[str], int]:
    """Seal one store: a sweep's (it has a ``sweep.json``) or the controls track's (``runs/<task>/``
    folders of agents); the lines to print and how many runs could not be sealed."""
    root = Path(store)
    if (root / SWEEP_JSON).is_file():
        results = ResultsStore(root)
        with results.lock():
            return results.upgrade()
    if any((root / RUNS).glob("*/*/seed*")):
        from sonic_rgc.controls.sweep import upgrade_store  # the controls track (loads torch)

        return upgrade_store(root)
    raise PathError(
        f"{root} is not a results store: it has no {SWEEP_JSON} (a sweep's store) and no "
        f"{RUNS}/<task>/<method>/seed<NN> folders (the controls track's)"
    )


def command(stores: Annotated[list[Path], tyro.conf.Positional]) -> None:
    """Write the manifests of results stores' runs stored before manifests (see the module docstring)."""
    failed = 0
    for store in stores:
        lines, not_sealed = upgrade(store)
        print("\n".join(lines))
        failed += not_sealed
    if failed:
        raise SystemExit(1)


def main(argv: list[str] | None = None) -> None:
    """Console entry point."""
    from sonic_rgc.cli import guarded  # the CLI's one-line errors (the CLI package imports this one)

    guarded(
        lambda: tyro.cli(
            command, args=sys.argv[1:] if argv is None else argv, prog="python -m sonic_rgc.sweep.upgrade"
        )
    )


if __name__ == "__main__":
    main()
