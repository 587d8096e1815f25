"""The ``spacerobot`` console script: ``spacerobot run ...`` and ``spacerobot sweep ...``.

``spacerobot run`` is ``python -m spacerobot.run`` (:mod:`spacerobot.study.run`)
and ``spacerobot sweep`` is ``python -m spacerobot.sweep``
(:mod:`spacerobot.sweep.cli`), with the same arguments and exit statuses.
"""
from __future__ import annotations

import sys

from . import __version__
from ._validate import CLIParser

COMMANDS = {"run": "run the cases of a TOML config, or a shipped example (--example, --list-examples)",
            "sweep": "run a grid sweep or Monte Carlo study of a config"}


def main(argv: list[str] | None = None) -> int:
    """Dispatch to the subcommand; returns its exit status (2 for a usage error)."""
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv and argv[0] == "run":
        from .study.run import main as run

        return run(argv[1:], prog="spacerobot run")
    if argv and argv[0] == "sweep":
        from .sweep.cli import main as sweep

        return sweep(argv[1:], prog="spacerobot sweep")
    parser = CLIParser(prog="spacerobot", description="Free-floating space manipulators: run studies and sweeps.",
                       epilog="'spacerobot COMMAND --help' describes each command.")
    parser.add_argument("--version", action="version", version=f"spacerobot {__version__}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, description in COMMANDS.items():
        commands.add_parser(name, help=description, add_help=False)
    parser.parse_args(argv)  # --help, --version or a usage error: each exits here
    parser.error("a COMMAND is required: " + ", ".join(COMMANDS))
    return 2  # not reached: CLIParser.error exits


if __name__ == "__main__":
    sys.exit(main())
