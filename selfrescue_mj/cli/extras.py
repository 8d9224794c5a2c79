"""The package's optional extras: which one a missing module belongs to, and the one line that says how to install it."""

from __future__ import annotations

import importlib

from selfrescue_mj.core.errors import SetupError

EXTRAS = {
    "figures": ("matplotlib", "PIL"),
    "baselines": ("torch", "stable_baselines3"),
    "ray": ("ray",),
    "validation": ("scipy",),
}
"""Each extra of pyproject.toml and the top-level modules it installs."""


def install_hint(extra: str) -> str:
    """How to install ``extra``, as a user of the installed package types it (not only from a checkout)."""
    return f"pip install 'selfrescue_mj[{extra}]'"


def missing_extra(err: ModuleNotFoundError) -> str | None:
    """The one line for a module of an extra that is not installed (None: not an extra's module)."""
    name = (err.name or "").partition(".")[0]
    for extra, modules in EXTRAS.items():
        if name in modules:
            return f"{name} is not installed; it comes with the {extra} extra: {install_hint(extra)}"
    return None


def need(extra: str, what: str) -> None:
    """SetupError, one line naming ``extra``, unless its modules import: called before any work, so
    a missing extra is known before hours of runs rather than after them. ``what`` needs it."""
    for module in EXTRAS[extra]:
        try:
            importlib.import_module(module)
        except ImportError:
            raise SetupError(f"{what} needs the {extra} extra ({module} is not installed): {install_hint(extra)}") from None
