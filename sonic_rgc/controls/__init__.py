"""The paper's controls track (its Figures 3-5): DDPG on a pendulum, a cart-pole and a ball-pushing
task whose physical parameters are task variables a curriculum sets at each episode's reset.

- :mod:`sonic_rgc.controls.settings`: every mass grid, limit, episode length and criterion, with why;
- :mod:`sonic_rgc.controls.envs`: the three Gymnasium environments (numpy only, no torch);
- :mod:`sonic_rgc.controls.ddpg`: the DDPG agent (PyTorch) with exact state dicts;
- :mod:`sonic_rgc.controls.bench`: the DDPG update against a plain eager reference.

Importing this package loads no torch; import ``sonic_rgc.controls.ddpg`` for the agent.
"""
