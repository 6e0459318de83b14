"""The class report (tennis_coach/report/class_report.py) in headless Chromium: no console
error, the screenshot shows the tables and the plots, the DOM holds the class's numbers, the
page is self-contained and escapes what the roster says. The clips are analyzed in this process
(`worker.analyze_clip`, no cluster) to keep the test short."""

import os
import re
import shutil
import subprocess
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import pytest

from tennis_coach.evaluation.api import write_outputs
from tennis_coach.evaluation.roster import load_roster
from tennis_coach.evaluation.store import ClipStore
from tennis_coach.evaluation.synthetic import LIBRARY_NAME, write_roster, write_synthetic_class
from tennis_coach.evaluation.tasks import BatchOptions, clip_task
from tennis_coach.evaluation.worker import analyze_clip

CHROMIUM = next((shutil.which(n) for n in ("chromium", "chromium-browser", "google-chrome")
                 if shutil.which(n)), None)
pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="no chromium on PATH (.ci/run "
                                                          "installs Debian's chromium)")
WINDOW = (1200, 3200)
ODD_NAME = '<i>Zoë & "Al"</i>'
HISTOGRAM_BLUE = (0x3B, 0x6E, 0xA5)  # plots.score_distribution_png's bars


def _chromium(page: Path, *flags: str) -> subprocess.CompletedProcess:
    sandbox = ["--no-sandbox"] if os.geteuid() == 0 else []
    return subprocess.run([CHROMIUM, "--headless", *sandbox, "--disable-gpu",
                           "--enable-logging=stderr", "--v=0", *flags, page.as_uri()],
                          capture_output=True, text=True, timeout=120)


def _console_lines(stderr: str) -> list[str]:
    return [line for line in stderr.splitlines() if ":CONSOLE" in line]


@pytest.fixture(scope="module")
def outdir(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("class")
    rows = pd.read_csv(write_synthetic_class(folder, n_students=3), dtype=str,
                       keep_default_na=False).to_dict("records")
    for row in rows:
        row["student"] = ODD_NAME if row["student"] == "student02" else row["student"]
    rows.append({**rows[0], "clip": "missing.json", "session": "after"})
    entries = load_roster(write_roster(folder / "full.csv", rows), missing_ok=True)
    options = BatchOptions(reference=folder / LIBRARY_NAME)
    out = folder / "out"
    store = ClipStore(out)
    tasks = [clip_task(e, options, options.fingerprint()) for e in entries.entries]
    records = []
    for task in tasks:
        record = None if task is None else analyze_clip(task)
        if record is not None:
            store.put({k: v for k, v in record.items() if k not in ("report_html", "cacheable")},
                      record["report_html"])
        records.append(record)
    write_outputs(entries, records, store, out, {})
    return out


def test_report_opens_without_console_errors_and_shows_tables_and_plots(outdir, tmp_path):
    shot = tmp_path / "report.png"
    run = _chromium(outdir / "report.html", f"--screenshot={shot}",
                    f"--window-size={WINDOW[0]},{WINDOW[1]}")
    assert shot.is_file(), run.stderr
    assert _console_lines(run.stderr) == []
    image = cv2.imread(str(shot))
    assert image.shape[:2] == (WINDOW[1], WINDOW[0])
    rgb = image[..., ::-1].reshape(-1, 3).astype(int)
    blue = np.all(np.abs(rgb - HISTOGRAM_BLUE) <= 6, axis=1).sum()
    assert blue > 2000  # the histogram's bars are drawn, not a broken image
    dark = (rgb.sum(axis=1) < 200).sum()
    assert dark > 20000  # text of the tables


def test_dom_holds_the_class_tables(outdir):
    run = _chromium(outdir / "report.html", "--dump-dom")
    dom = run.stdout
    for table in ("summary", "table1", "table2", "clips"):
        assert f'id="{table}"' in dom
    assert len(re.findall(r'<img [^>]*src="data:image/png;base64,', dom)) == 3
    assert "student01" in dom and "teaching effect" in dom
    assert "&lt;i&gt;Zoë &amp; \"Al\"&lt;/i&gt;" in dom and "<i>Zoë" not in dom
    assert "not found" in dom  # the missing clip's row
    assert len(re.findall(r'<a href="reports/[^"]+\.report\.html">', dom)) == 5


def test_page_is_self_contained_and_links_exist(outdir):
    html = (outdir / "report.html").read_text()
    assert not re.search(r'(src|href)="(https?:)?//', html)
    assert "<script" not in html
    for link in re.findall(r'href="([^"]+)"', html):
        assert (outdir / link).is_file(), link


def test_console_check_sees_a_script_error(tmp_path):
    page = tmp_path / "broken.html"
    page.write_text("<html><body><p>x</p><script>undefined_function();</script></body></html>")
    lines = _console_lines(_chromium(page, "--dump-dom").stderr)
    assert any("undefined_function" in line for line in lines)
