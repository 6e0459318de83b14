"""The store of finished clips (tennis_coach/evaluation/store.py): nothing half-written or
foreign is read back, a killed run's temporary files are removed, every write is logged."""

import json

from tennis_coach.evaluation.store import ClipStore


def test_round_trip_and_log(tmp_path):
    store = ClipStore(tmp_path)
    store.put({"key": "abc", "status": "ok"}, "<html></html>")
    assert store.get("abc") == {"key": "abc", "status": "ok"}
    assert store.report_path("abc").read_text() == "<html></html>"
    store.put({"key": "def", "status": "bad clip"}, None)
    assert not store.report_path("def").exists()
    assert store.computed_keys() == ["abc", "def"]
    assert store.get("nothing") is None


def test_half_written_or_foreign_records_are_not_read(tmp_path):
    store = ClipStore(tmp_path)
    (store.folder / "abc.json").write_text('{"key": "abc", "sta')  # cut short
    assert store.get("abc") is None
    (store.folder / "def.json").write_text(json.dumps({"key": "other"}))
    assert store.get("def") is None


def test_temporary_files_of_a_killed_run_are_removed(tmp_path):
    folder = tmp_path / ".clips"
    folder.mkdir()
    stale = folder / ".abc.tmp.999999999.a1b2c3d4.json"  # no such process
    stale.write_text("{")
    ClipStore(tmp_path)
    assert not stale.exists()
