"""Command-line flags built from a training config dataclass: one flag per field, its
help from the field's metadata and its default from the field, so every default is
stated once, in the dataclass (:mod:`ecl_agent.configs`).

Example:
    >>> import argparse
    >>> from ecl_agent.proposals import ProposalConfig
    >>> p = argparse.ArgumentParser()
    >>> add_config_flags(p, ProposalConfig)
    >>> config_of(ProposalConfig, p.parse_args(["--steps", "20"])).steps
    20
    >>> to_argv({"steps": 20, "words": 1.0})
    ['--steps', '20', '--words', '1.0']
"""

from __future__ import annotations

import argparse
import dataclasses


def flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def _type_of(value):
    if isinstance(value, bool):
        raise TypeError("boolean settings need a BooleanOptionalAction flag")
    return type(value)


def add_config_flags(p: argparse.ArgumentParser, cls, defaults: bool = True) -> None:
    """One flag per field of ``cls`` (its metadata's ``help``, and ``choices`` where
    given). ``defaults=False``: every flag defaults to None (several configs share one
    parser; :func:`given` then picks what was set)."""
    base = cls()
    for f in dataclasses.fields(cls):
        value = getattr(base, f.name)
        help_ = f.metadata.get("help", "")
        kw = {"default": value if defaults else None, "help": f"{help_} (default {value})"}
        if "choices" in f.metadata:
            kw["choices"] = list(f.metadata["choices"])
        if isinstance(value, bool):
            p.add_argument(flag(f.name), action=argparse.BooleanOptionalAction, **kw)
        elif isinstance(value, tuple):
            p.add_argument(flag(f.name), type=type(value[0]), nargs="+", **kw)
        else:
            p.add_argument(flag(f.name), type=_type_of(value), **kw)


def given(cls, args) -> dict:
    """The fields of ``cls`` set on the command line (flags added with defaults=False)."""
    return {f.name: getattr(args, f.name) for f in dataclasses.fields(cls)
            if getattr(args, f.name, None) is not None}


def config_of(cls, args):
    """``cls`` with every field read from ``args`` (its defaults where a flag was not
    given)."""
    from ecl_agent.configs import from_dict
    return from_dict(cls, given(cls, args))


def to_argv(settings: dict) -> list[str]:
    """Flags that set ``settings`` (field name -> value) on a command line."""
    argv: list[str] = []
    for name, value in settings.items():
        if isinstance(value, bool):
            argv.append(flag(name) if value else "--no-" + name.replace("_", "-"))
        elif isinstance(value, (list, tuple)):
            argv += [flag(name), *map(str, value)]
        else:
            argv += [flag(name), str(value)]
    return argv
