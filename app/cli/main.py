"""The ``droneroute`` command line.

Each subcommand lives in its own module under ``app/cli/`` exposing ``register(subparsers)``;
``COMMANDS`` maps each command name to its module. A command line naming one command
imports (and registers) only that command's module, so ``droneroute optimum`` never pays
for the planner's, the calibration's or the server's imports; ``--help`` and unknown
commands register them all. Exit codes (contract): 0 success, 1 some jobs failed
(batch), 2 invalid input (a problem+json body on standard error), 3 infeasible plan.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import types

# Command name -> the module that registers it (several names may share a module).
COMMANDS: dict[str, str] = {
    "optimum": "app.cli.energy",
    "range": "app.cli.energy",
    "mission": "app.cli.energy",
    "curve": "app.cli.energy",
    "serve": "app.cli.serve",
    "worker": "app.cli.serve",
    "openapi": "app.cli.serve",
    "plan": "app.cli.plan",
    "evaluate": "app.cli.evaluate",
    "drones": "app.cli.drones",
    "calibrate": "app.cli.calibrate",
    "figures": "app.cli.figures",
    "validate": "app.cli.validate",
    "batch": "app.cli.batch",
}
COMMAND_MODULES: tuple[str, ...] = tuple(dict.fromkeys(COMMANDS.values()))


class _Parser(argparse.ArgumentParser):
    """argparse that reports usage errors as problem JSON with exit 2, like bad input."""

    def error(self, message: str) -> None:  # type: ignore[override]
        from app.cli.common import emit_problem
        from app.problems import problem

        self.print_usage(sys.stderr)
        emit_problem(problem(400, "Invalid command line", message, "usage"))
        sys.exit(2)


def _modules_for(argv: list[str]) -> tuple[str, ...]:
    """The command modules a command line needs: its command's alone, or all of them."""
    # The program itself takes no option but --help, so the command is the first word;
    # anything else (--help, a typo) gets the whole parser and its full usage message.
    if argv and argv[0] in COMMANDS:
        return (COMMANDS[argv[0]],)
    return COMMAND_MODULES


def build_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    """The argument parser; with ``argv``, only the command it names is registered.

    Parameters
    ----------
    argv
        The command line (without the program name) the parser is for; ``None`` builds
        the whole parser (every command, for ``--help``).
    """
    parser = _Parser(
        prog="droneroute",
        description="Energy-optimal multirotor delivery: optimum, range, mission, curve, plan.",
    )
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name in COMMAND_MODULES if argv is None else _modules_for(argv):
        importlib.import_module(name).register(sub)
    return parser


PLUGINS_ENV = "PYDANTIC_DISABLE_PLUGINS"


def _without_pydantic_plugins() -> None:
    """Run with pydantic's plugins off unless the environment asks for them.

    droneroute uses no pydantic plugin, and looking for them is a quarter of what
    ``import numpy`` costs a command: pydantic's plugin loader imports
    ``importlib.metadata`` (email, zipfile, csv...) to scan every installed package's entry
    points. With ``PYDANTIC_DISABLE_PLUGINS=__all__`` (pydantic's own switch, set here
    unless already set: ``PYDANTIC_DISABLE_PLUGINS=`` turns plugins back on) its loader
    returns no plugin; the loader module is then given as exactly that, so that it is not
    even imported. Child processes (workers) inherit the setting.
    """
    if "pydantic" in sys.modules:  # called in a process that already runs pydantic
        return
    os.environ.setdefault(PLUGINS_ENV, "__all__")
    if os.environ[PLUGINS_ENV] not in ("__all__", "1", "true"):
        return
    loader = types.ModuleType("pydantic.plugin._loader", "No plugins (PYDANTIC_DISABLE_PLUGINS).")
    loader.get_plugins = _no_plugins  # type: ignore[attr-defined]
    sys.modules.setdefault(loader.__name__, loader)


def _no_plugins() -> tuple[()]:
    """What pydantic's ``get_plugins`` answers when plugins are disabled."""
    return ()


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script; returns the exit code."""
    _without_pydantic_plugins()
    argv = sys.argv[1:] if argv is None else argv
    args = build_parser(argv).parse_args(argv)
    code = args.handler(args)
    return int(code or 0)


if __name__ == "__main__":
    sys.exit(main())


def run() -> None:
    """Console-script wrapper: exit with :func:`main`'s code."""
    sys.exit(main())
