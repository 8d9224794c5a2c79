"""Sweeps: grids of training runs times seeds, run on local cores or a Ray cluster, each finished run a row of a resumable results table.

``spec`` reads a sweep (TOML, JSON or flags; the paper's Fig. 4 ships as ``fig4_paper.toml`` and
``fig4_rover.toml``), ``engine`` runs it into a folder, ``backends`` says where, ``tables`` prints
what the results say.
"""
