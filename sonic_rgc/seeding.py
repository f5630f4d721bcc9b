"""One way to derive seeds: every random stream of a run comes from the run's one seed and a name.

``derive_seed(seed, *words)`` is ``SeedSequence([seed, *words])``'s first 32-bit word; string words
are first hashed (CRC-32), integer words taken as they are. Distinct word lists give independent
streams, so adding a stream never shifts another. The words name the consumer:

- the trainer's sub-seeds of the run seed (``TRAINER_STREAMS``: ``agent`` for network
  initialisation, noise, acting and replay sampling; ``curriculum``; ``workers`` for the env worker
  processes; ``evaluation`` for the paired evaluation episodes), and the continuation after a resume
  (``resume``, the step it resumed at);
- an env worker's env (its index, its process generation after restarts, its build count);
- a curriculum evaluation episode (round id, index: the same before and after training);
- a curriculum's own streams (RgC's bandit, scaler and evaluation draws; EPOpt's tie-breaking);
- a results table row's bootstrap (game, split, level set, label).

``derived_rng`` gives a generator seeded from the same words (numpy's SeedSequence directly). The
``rainbow`` package, which knows nothing of this harness, splits its agent seed on its own.
"""

from __future__ import annotations

import zlib

import numpy as np

TRAINER_STREAMS = ("agent", "curriculum", "workers", "evaluation")
"""The consumers of a run seed that the trainer hands a sub-seed each."""


def _entropy(seed: int, words: tuple[int | str, ...]) -> list[int]:
    return [int(seed), *(zlib.crc32(w.encode()) if isinstance(w, str) else int(w) for w in words)]


def derive_seed(seed: int, *words: int | str) -> int:
    """The 32-bit seed of the stream named ``words`` under ``seed``."""
    return int(np.random.SeedSequence(_entropy(seed, words)).generate_state(1)[0])


def derived_rng(seed: int, *words: int | str) -> np.random.Generator:
    """A generator for the stream named ``words`` under ``seed``."""
    return np.random.default_rng(np.random.SeedSequence(_entropy(seed, words)))
