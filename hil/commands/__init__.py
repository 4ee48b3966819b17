"""``tdsp hil`` subcommand modules (see :mod:`hil.cli`)."""
