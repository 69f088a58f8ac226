"""CLI subcommands, one module each.

Each module defines ``register(subparsers)`` that adds its parser and sets ``func`` to a handler
``(args) -> int``. Like :mod:`afford_sim.cli`, these modules are allowed to print. To add a
command, write its module and add its name to :data:`COMMAND_MODULES`.
"""

COMMAND_MODULES: tuple[str, ...] = (
    "train",
    "detect",
    "demo",
    "catalogue",
    "build_descriptors",
    "agglomerate",
    "legacy",
    "scene",
    "validate",
    "batch",
    "saliency",
)
"""Modules (under ``afford_sim.commands``) whose ``register`` the CLI calls, in help order."""
