"""Training configurations as frozen dataclasses: each default stated once, in its field.

A trainable module declares its settings as a frozen dataclass whose fields carry
their help text (:func:`setting`); the command line builds one flag per field from it
(``tools/config_flags.py``), and a checkpoint stores the config as a plain dict, so a
rerun into the same run directory with other settings is refused by name
(:func:`refuse_changes`) instead of silently resuming a different model.

Example:
    >>> from dataclasses import dataclass
    >>> @dataclass(frozen=True)
    ... class Toy:
    ...     steps: int = setting(10, "optimisation steps")
    ...     lr: float = setting(1e-3, "learning rate")
    >>> from_dict(Toy, {"steps": 20})
    Toy(steps=20, lr=0.001)
    >>> changes(Toy(), Toy(steps=20))
    ['steps 10 -> 20']
"""

from __future__ import annotations

import dataclasses
from pathlib import Path


def setting(default, help: str):
    """A config field with its default and its help text (the flag's ``--help``)."""
    return dataclasses.field(default=default, metadata={"help": help})


def help_of(cls, name: str) -> str:
    """The help text of field ``name`` of config class ``cls``."""
    for f in dataclasses.fields(cls):
        if f.name == name:
            return f.metadata.get("help", "")
    raise KeyError(f"{cls.__name__} has no field {name!r}")


def from_dict(cls, d: dict):
    """``cls(**d)``; unknown keys are refused by name (lists become tuples where the
    default is a tuple, as JSON and checkpoints store them)."""
    known = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(d) - set(known))
    if unknown:
        raise ValueError(f"{cls.__name__}: unknown settings {unknown}")
    values = {k: tuple(v) if isinstance(known[k].default, tuple) and isinstance(v, list) else v
              for k, v in d.items()}
    return cls(**values)


def changes(old, new, ignore=()) -> list[str]:
    """``"name old -> new"`` for every field where two configs of one class differ."""
    return [f"{f.name} {getattr(old, f.name)!r} -> {getattr(new, f.name)!r}"
            for f in dataclasses.fields(new)
            if f.name not in ignore and getattr(old, f.name) != getattr(new, f.name)]


def refuse_removed(path, stored: dict, removed: dict) -> None:
    """Refuse a checkpoint whose stored settings (``stored``) used an option that is gone
    (``removed``: option -> the only value it may still have), naming each."""
    used = [f"{k}={stored[k]!r}" for k, v in removed.items() if k in stored and stored[k] != v]
    if used:
        raise ValueError(f"{path}: trained with a removed option ({', '.join(used)}); "
                         "train into a new --out")


def refuse_changes(path: Path, old, new, ignore=()) -> None:
    """Raise ``ValueError`` naming each setting in which the checkpoint ``path`` (trained
    with ``old``) differs from the requested ``new``, outside ``ignore``."""
    diff = changes(old, new, ignore)
    if diff:
        raise ValueError(f"{path}: trained with other settings ({', '.join(diff)}); "
                         "train into a new --out or use the same settings")
