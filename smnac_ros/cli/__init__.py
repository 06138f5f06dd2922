"""
The ``smnac`` command line: ``smnac sim|demo|report|switch|bench|identify``.

Each sub-command lives in its own module of this package and exposes ``add_parser(subparsers)``
(which registers its options and sets ``func``) and a ``run(args) -> int``.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from smnac_ros.core.errors import SmnacError

__all__ = ['main', 'build_parser']

#: sub-command name -> module under smnac_ros.cli
SUBCOMMANDS = ('sim', 'demo', 'report', 'switch', 'bench', 'identify')


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose usage errors are one line and exit 2."""

    def error(self, message: str) -> None:  # noqa: D102
        self.exit(2, f'{self.prog}: error: {message}\n')


def build_parser() -> argparse.ArgumentParser:
    """Build the ``smnac`` parser with every sub-command that is installed."""
    parser = _Parser(
        prog='smnac',
        description='Sliding mode neuro-adaptive control of a Pioneer-style robot.')
    sub = parser.add_subparsers(dest='command', metavar='COMMAND', parser_class=_Parser)
    sub.required = True
    for name in SUBCOMMANDS:
        try:
            module = importlib.import_module(f'smnac_ros.cli.{name}')
        except ModuleNotFoundError as exc:
            if exc.name != f'smnac_ros.cli.{name}':
                raise
            continue
        module.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run ``smnac``; a user error prints one line ``smnac: error: ...`` and returns 2."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except SmnacError as exc:
        print(f'smnac {args.command}: error: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f'smnac {args.command}: interrupted', file=sys.stderr)
        return 130


if __name__ == '__main__':
    sys.exit(main())
