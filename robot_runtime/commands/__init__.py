"""``tdsp`` subcommand modules of the robot runtime (see :mod:`robot_runtime.cli`)."""
