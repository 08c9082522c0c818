"""The installed dependencies are exactly the ones requirements.lock pins."""

from __future__ import annotations

import re
from importlib import metadata
from pathlib import Path

LOCK = Path(__file__).resolve().parents[1] / "requirements.lock"


def _normal(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def read_lock(path: Path = LOCK) -> dict[str, str]:
    pins = {}
    for n, line in enumerate(path.read_text().splitlines(), 1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        name, sep, version = line.partition("==")
        assert sep and name and version, f"{path.name}:{n}: not an exact pin: {line!r}"
        pins[_normal(name)] = version.strip()
    return pins


def test_lock_pins_every_direct_dependency():
    pins = read_lock()
    project = metadata.distribution("ecl-sim")
    for req in project.requires or []:
        if "extra ==" in req and "dev" not in req:
            continue  # optional extras (ray) are not installed by `make`
        name = _normal(re.split(r"[<>=!~;\[ ]", req, maxsplit=1)[0])
        assert name in pins, f"{name} (required by ecl-sim) is not pinned in {LOCK.name}"


def test_installed_versions_match_the_lock():
    wrong = []
    for name, version in read_lock().items():
        try:
            installed = metadata.version(name)
        except metadata.PackageNotFoundError:
            wrong.append(f"{name}: not installed (locked {version})")
            continue
        if installed != version:
            wrong.append(f"{name}: installed {installed}, locked {version}")
    assert not wrong, "the venv differs from requirements.lock (run `make` afresh): " + \
        "; ".join(wrong)
