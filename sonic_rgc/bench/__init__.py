"""The harness's benchmarks, one module per component, each a ``bench.py`` sub-command with ``main(argv)``.

- :mod:`sonic_rgc.bench.envs`: the emulator, the wrapper stack and subprocess workers (Airstriker);
- :mod:`sonic_rgc.bench.transport`: worker-to-learner observations, pipes against shared memory;
- :mod:`sonic_rgc.bench.synthetic`: the synthetic platformer's frames/s against the emulator's;
- :mod:`sonic_rgc.bench.train`: end-to-end training steps/s against the learner-bound rate;
- :mod:`sonic_rgc.bench.ddpg`: the controls track's DDPG update against a plain eager reference;
- :mod:`sonic_rgc.bench.gpu`: all of them as one budgeted run for a GPU machine.

The learner's own benchmark is :mod:`rainbow.bench`, in its layer (it knows nothing of Sonic).
``scripts/bench.py`` (:mod:`sonic_rgc.cli.bench`) dispatches to them all; the figures measured, with
their date and machine, are in ``docs/benchmarks.md`` and ``docs/architecture.md``.
"""
