"""The simulated world: venue, obstacles, walking people and differential-drive robots.

- :mod:`hil.world.scenario`: ``Scenario`` (strict TOML model), ``load_scenario(name_or_path)``,
  ``list_scenarios()``, ``with_overrides(scenario, **fields)``.
- :mod:`hil.world.simulation`: ``World(scenario, seed)`` with ``step(commands)``,
  ``snapshot()``, ``proximity(robot_id)`` / ``proximity_all()``, ``odometry(robot_id)``,
  ``true_pose(robot_id)``, ``people_attributes()``, ``query_people()``, ``t``, ``step_count``.
- :mod:`hil.world.state`: the frozen records handed to the renderer.
- :mod:`hil.world.appearance`: the cast (the paper's three query people + random visitors) and
  the reference descriptions; :mod:`hil.world.people`, :mod:`hil.world.robots`,
  :mod:`hil.world.venue`, :mod:`hil.world.geometry`: the parts.
"""
