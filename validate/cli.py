"""The ``twinplan`` command. Only ``main`` parses arguments and exits."""

from __future__ import annotations

import argparse
import logging
import sys

from planner import __version__, systems
from planner.errors import TwinplanError

log = logging.getLogger(__name__)


def _versions() -> str:
    import casadi
    import mujoco

    return f"twinplan {__version__} (casadi {casadi.__version__}, mujoco {mujoco.__version__})"


def cmd_list(args: argparse.Namespace) -> int:
    if not systems.REGISTRY:
        print("no systems registered")
    for name, system in sorted(systems.REGISTRY.items()):
        print(f"{name:16s} {system.summary}")
    return 0


class _Parser(argparse.ArgumentParser):
    """Usage errors as one line and exit code 2."""

    def error(self, message: str):
        self.exit(2, f"error: {self.prog}: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="twinplan", description=__doc__)
    parser.add_argument("--version", action="version", version=_versions())
    parser.add_argument("--debug", action="store_true", help="show tracebacks")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    sub.add_parser("list", help="list the registered systems").set_defaults(func=cmd_list)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.debug else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    try:
        return args.func(args)
    except TwinplanError as e:
        if args.debug:
            raise
        print(f"error: {e}", file=sys.stderr)
        return e.exit_code
    except KeyboardInterrupt:
        return 130
    except Exception as e:  # an internal error: one line unless --debug
        if args.debug:
            raise
        print(f"error: internal: {type(e).__name__}: {' '.join(str(e).split())}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
