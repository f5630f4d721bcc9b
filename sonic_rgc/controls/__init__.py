"""The paper's controls track (its Figures 3-5): DDPG on a pendulum, a cart-pole and a ball-pushing
task whose physical parameters are task variables a curriculum sets at each episode's reset.

- :mod:`sonic_rgc.controls.settings`: every mass grid, limit, episode length and criterion, with why;
- :mod:`sonic_rgc.controls.envs`: the three Gymnasium environments (numpy only, no torch);
- :mod:`sonic_rgc.controls.ddpg`: the DDPG agent (PyTorch) with exact state dicts, and its replay ring;
- :mod:`sonic_rgc.controls.config`: ``ControlsConfig``, one agent's task, method, seed and budget;
- :mod:`sonic_rgc.controls.learner`: the DDPG agent, its replay and update schedule as the round runner's
  learner;
- :mod:`sonic_rgc.controls.inprocess`: the task environment as the round runner's environments (in process);
- :mod:`sonic_rgc.controls.train`: one agent's run: the round runner (:mod:`sonic_rgc.train.loop`) with
  these parts, checkpoints, records and the final test;
- :mod:`sonic_rgc.controls.evaluation`: the test grid, played greedily, into ``evaluation.csv``;
- :mod:`sonic_rgc.controls.sweep`: agents as subprocesses and the results store;
- :mod:`sonic_rgc.controls.figures`: the store read into scores, the tables and the figures;
- :mod:`sonic_rgc.controls.claims`: the paper's claims on Figures 3-5, by the one verdict rule;
- :mod:`sonic_rgc.controls.report`: a task's figure, tables and claims drawn together.

Its benchmark (the DDPG update against a plain eager reference) is :mod:`sonic_rgc.bench.ddpg`.

Importing this package loads no torch; import ``sonic_rgc.controls.ddpg`` for the agent.
"""
