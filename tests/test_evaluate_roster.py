"""Rosters (tennis_coach/evaluation/roster.py): CSV and folder input, session order, and every
malformed roster refused up front with its line, before any clip is analyzed."""

from pathlib import Path

import pandas as pd
import pytest

from tennis_coach.cli import main
from tennis_coach.errors import InputError
from tennis_coach.evaluation.roster import load_roster, session_order


@pytest.fixture
def clips(tmp_path: Path) -> Path:
    for name in ("a1.json", "a2.json", "b1.json"):
        (tmp_path / name).write_text("{}")
    return tmp_path


def _roster(folder: Path, text: str) -> Path:
    path = folder / "roster.csv"
    path.write_text(text)
    return path


def test_csv_roster_with_optional_columns(clips):
    roster = load_roster(_roster(clips, "student,clip,session,stroke,handedness,slow_motion,"
                                        "body_mass_kg\nann,a1.json,before,forehand,left,4,55\n"
                                        "ann,a2.json,after,,,,\nbob,b1.json,after,,,auto,\n"))
    first, second, third = roster.entries
    assert (first.student, first.session, first.clip) == ("ann", "before", clips / "a1.json")
    assert (first.stroke, first.handedness, first.slow_motion, first.body_mass_kg) == \
        ("forehand", "left", 4.0, 55.0)
    assert (second.stroke, second.handedness, second.slow_motion) == (None, None, None)
    assert third.slow_motion == "auto"
    assert roster.students == ["ann", "bob"]
    assert roster.sessions == ("before", "after")
    assert roster.sessions_of("bob") == ["after"]
    assert first.line == "line 2"


@pytest.mark.parametrize("text, message", [
    ("student,clip\nann,a1.json\n", "missing column(s) session"),
    ("student,clip,session,age\nann,a1.json,before,12\n", "unknown column(s) 'age'"),
    ("student,clip,session\nann,a1.json,before\nann,a2.json,after\nann,a1.json,before\n",
     "line 4: duplicate of line 2"),
    ("student,clip,session\nann,a1.json,before\nann,gone.json,after\n",
     "line 3: clip not found"),
    ("student,clip,session\nann,a1.json,\n", "line 2: empty session"),
    ("student,clip,session,handedness\nann,a1.json,before,both\n", "line 2: handedness"),
    ("student,clip,session,slow_motion\nann,a1.json,before,-2\n", "line 2: slow_motion must be"),
    ("student,clip,session,slow_motion\nann,a1.json,before,fast\n", "must be a number"),
    ("student,clip,session,body_mass_kg\nann,a1.json,before,900\n", "line 2: body_mass_kg"),
    ("", "the roster is empty"),
    ("student,clip,session\n", "the roster has no clip"),
    ('student,clip,session\nann,"a1.json,before\n', "not a readable CSV roster"),
])
def test_malformed_roster_is_refused_with_its_line(clips, text, message):
    with pytest.raises(InputError, match=message.replace("(", r"\(").replace(")", r"\)")):
        load_roster(_roster(clips, text))


def test_missing_clip_kept_when_asked(clips):
    roster = load_roster(_roster(clips, "student,clip,session\nann,gone.json,after\n"),
                         missing_ok=True)
    assert roster.entries[0].clip == clips / "gone.json"


def test_cli_refuses_a_malformed_roster_before_any_work(clips, capsys):
    outdir = clips / "out"
    roster = _roster(clips, "student,clip,session\nann,a1.json,before\nann,nope.json,after\n")
    assert main(["evaluate", str(roster), "-o", str(outdir)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "line 3: clip not found" in err[0]
    assert not (outdir / ".clips").exists()  # nothing was started


def test_cli_refuses_a_stroke_class_the_library_lacks(clips, capsys):
    roster = _roster(clips, "student,clip,session,stroke\nann,a1.json,before,lob\n")
    assert main(["evaluate", str(roster), "-o", str(clips / "out")]) == 2
    assert "line 2: no reference for stroke class 'lob'" in capsys.readouterr().err


def test_folder_roster_sessions_from_names_and_subfolders(tmp_path):
    for path in ("ann/before_fh.json", "ann/after-fh.json", "ann/notes.txt",
                 "bob/2024-05-01/serve.json", "bob/2024-03-01/serve.json", "cid/rally.json",
                 "cid/.hidden.json"):
        (tmp_path / path).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / path).write_text("{}")
    roster = load_roster(tmp_path)
    got = {(e.student, e.session, e.clip.name) for e in roster.entries}
    assert got == {("ann", "before", "before_fh.json"), ("ann", "after", "after-fh.json"),
                   ("bob", "2024-05-01", "serve.json"), ("bob", "2024-03-01", "serve.json"),
                   ("cid", "single", "rally.json")}
    assert roster.sessions_of("bob") == ["2024-03-01", "2024-05-01"]
    assert roster.sessions_of("ann") == ["before", "after"]  # not alphabetical


def test_folder_without_student_folders_is_refused(tmp_path):
    (tmp_path / "clip.json").write_text("{}")
    with pytest.raises(InputError, match="no student subfolder"):
        load_roster(tmp_path)


def test_session_order():
    assert session_order(["after", "before"]) == ("before", "after")
    assert session_order(["post", "pre", "post"]) == ("pre", "post")
    assert session_order(["2024-06-01", "2024-01-15"]) == ("2024-01-15", "2024-06-01")
    assert session_order(["week 3", "week 1"]) == ("week 3", "week 1")  # roster order
    assert session_order(["after", "single", "week 2", "before"]) == (
        "before", "single", "week 2", "after")


def test_dataframe_roster(clips):
    table = pd.DataFrame({"student": ["ann"], "clip": [str(clips / "a1.json")],
                          "session": ["before"], "slow_motion": [float("nan")]})
    assert load_roster(table).entries[0].slow_motion is None
