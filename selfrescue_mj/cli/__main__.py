"""``python -m selfrescue_mj.cli``: the same as the ``selfrescue-mj`` command."""

from selfrescue_mj.cli import main

main()
