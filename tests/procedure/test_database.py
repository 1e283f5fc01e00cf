"""The dock database file: what it accepts, what it rejects (one line naming the entry)."""

from __future__ import annotations

import pytest

from mppidock.errors import ParameterError
from mppidock.procedure.database import load_docks, parse_docks


def test_examples_database_loads_with_its_staging_poses():
    db = load_docks("examples/docks.toml")
    assert db.ids == ("A", "B", "C")
    a = db.get("A")
    assert a.staging == 6.0  # depth / 2 + 4 m
    assert list(a.staging_pose()) == [4.0, -5.0, 0.0]
    assert db.get("C").staging == 7.0
    assert db.get("Z") is None
    walls = db.wall_obstacles(__import__("mppidock.config").config.DockConfig(), "A")
    assert len(walls) == 6 and all("berth" in w.name for w in walls)


@pytest.mark.parametrize("docks, words", [
    ([], "at least one [[docks]]"),
    ([{"pose": [0, 0, 0]}], "missing id"),
    ([{"id": "A"}], "missing pose"),
    ([{"id": "", "pose": [0, 0, 0]}], "non-empty string"),
    ([{"id": "A", "pose": [0, 0]}], "pose must be three finite numbers"),
    ([{"id": "A", "pose": [0, 0, 0], "width": -1}], "width must be in"),
    ([{"id": "A", "pose": [0, 0, 0], "depth": "4"}], "depth must be a finite number"),
    ([{"id": "A", "pose": [0, 0, 0], "colour": "red"}], "unknown key 'colour'"),
    ([{"id": "A", "pose": [0, 0, 0], "staging_distance": 1.0}], "beyond the open face"),
    ([{"id": "A", "pose": [0, 0, 0]}, {"id": "A", "pose": [30, 0, 0]}], "appears twice"),
    ([{"id": "A", "pose": [0, 0, 0]}, {"id": "B", "pose": [5, 0, 0]}], "apart"),
    ([{"id": "A", "pose": [0, 0, 0]}, {"id": "B", "pose": [-8, 0, 0]}], "staging pose"),
])
def test_bad_entries_raise_naming_the_entry_and_key(docks, words):
    with pytest.raises(ParameterError) as info:
        parse_docks({"docks": docks}, "f.toml")
    assert words in str(info.value)
    assert info.value.field == "docks" and "\n" not in str(info.value)


def test_bad_files(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[[docks]\nid = ")
    with pytest.raises(ParameterError, match="not valid TOML"):
        load_docks(bad)
    with pytest.raises(ParameterError, match="not a readable file"):
        load_docks(tmp_path / "missing.toml")
    top = tmp_path / "top.toml"
    top.write_text('berths = 1\n')
    with pytest.raises(ParameterError, match="unknown key 'berths'"):
        load_docks(top)
