"""Atomic writes: all-or-nothing, and the permissions of a plain open()."""

import os
import stat

import pytest

from assembly_common.atomic_io import atomic_write, atomic_write_text


def test_atomic_write_replaces_whole_file_with_plain_permissions(tmp_path):
    p = tmp_path / "a.json"
    atomic_write_text(p, "one")
    plain = tmp_path / "plain"
    plain.write_text("x")
    assert p.read_text() == "one"
    assert stat.S_IMODE(os.stat(p).st_mode) == stat.S_IMODE(os.stat(plain).st_mode)


def test_killed_writer_leaves_old_file_and_no_temp(tmp_path):
    p = tmp_path / "a.txt"
    atomic_write_text(p, "old")

    def dies(tmp):
        with open(tmp, "w") as f:
            f.write("half")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        atomic_write(p, dies)
    assert p.read_text() == "old"
    assert sorted(os.listdir(tmp_path)) == ["a.txt"]
