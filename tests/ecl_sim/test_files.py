"""Atomic text writes."""

from __future__ import annotations

from ecl_sim.files import write_text_atomic


def test_write_text_atomic_creates_parents_replaces_and_leaves_no_temporary(tmp_path):
    path = tmp_path / "a" / "b.json"
    write_text_atomic(path, "one")
    write_text_atomic(path, "two")
    assert path.read_text() == "two"
    assert sorted(p.name for p in path.parent.iterdir()) == ["b.json"]
