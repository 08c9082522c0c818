"""Building the ``ecl`` command tree."""

from __future__ import annotations


def add_command(subparsers, name: str, help: str, add_arguments, **defaults):
    """A subcommand: its parser, its arguments (``add_arguments(parser)``) and the
    defaults that route it (``func=...`` or, under ``ecl train``, ``train=...``)."""
    p = subparsers.add_parser(name, help=help)
    add_arguments(p)
    p.set_defaults(**defaults)
    return p
