"""Issue 30: an exported controller is written whole or not at all (a full disk midway leaves nothing)."""

import errno

import pytest

import adaptcomp._io as io
from adaptcomp.deploy.export import export_scenario
from adaptcomp.errors import OutputError
from adaptcomp.files.scenario import find, load


@pytest.fixture(scope="module")
def export():
    ex = export_scenario(load(find("yoo-yang-2005")), "proposed", ts=1e-3)
    assert len(ex.files) >= 4  # the header, the source, example_main.c, README.md
    return ex


def _full_disk_on_the_third_file(monkeypatch):
    calls = []
    real = io._write_synced

    def writer(path, data):
        calls.append(path.name)
        if len(calls) == 3:
            raise OSError(errno.ENOSPC, "No space left on device", str(path))
        real(path, data)

    monkeypatch.setattr(io, "_write_synced", writer)
    return calls


def test_a_full_disk_midway_leaves_none_of_the_files(tmp_path, monkeypatch, export):
    calls = _full_disk_on_the_third_file(monkeypatch)
    out = tmp_path / "ctl"
    with pytest.raises(OutputError) as err:
        export.write(out)
    third = list(export.files)[2]
    assert calls[-1] == third and err.value.file == str(out / third)
    assert "the disk is full" in str(err.value)
    assert list(tmp_path.iterdir()) == []  # nothing of the set (not the .h and .c without the rest), no temporary


def test_a_full_disk_midway_keeps_the_previous_export_whole(tmp_path, monkeypatch, export):
    out = tmp_path / "ctl"
    (out).mkdir()
    (out / "notes.txt").write_text("mine")
    before = export.write(out)
    assert sorted(p.name for p in before) == sorted(export.files)
    old = {p.name: p.read_text() for p in out.iterdir()}
    export.files = {name: text + "\n/* changed */\n" for name, text in export.files.items()}
    _full_disk_on_the_third_file(monkeypatch)
    with pytest.raises(OutputError):
        export.write(out)
    assert {p.name: p.read_text() for p in out.iterdir()} == old  # as it was: every old file, nothing new
    assert [p.name for p in tmp_path.iterdir()] == ["ctl"]


def test_a_write_without_failure_writes_every_file(tmp_path, export):
    paths = export.write(tmp_path / "a" / "b")
    assert [p.name for p in paths] == list(export.files)
    assert all(p.read_text() == export.files[p.name] for p in paths)
    assert sorted(p.name for p in (tmp_path / "a").iterdir()) == ["b"]
