"""End to end in a real browser: headless Debian chromium driven by Playwright against
`tennis-coach serve` (a class, a student and a session made through the forms, a rendered clip
uploaded through the file input, its progress bar, score, advice, the playing video, stroke
seeking, the student and class pages), with a screenshot of each page as test artifacts
(TENNIS_COACH_ARTIFACTS, default .artifacts/web)."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

playwright_api = pytest.importorskip("playwright.sync_api", reason="pip playwright is absent")
CHROMIUM = shutil.which("chromium")
pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed "
                                                         "(apt-get install chromium)")

from web_support import Server, video_clip  # noqa: E402

ARTIFACTS = Path(os.environ.get("TENNIS_COACH_ARTIFACTS",
                                Path(__file__).resolve().parents[1] / ".artifacts" / "web"))


def test_teacher_flow_in_chromium(tmp_path):
    clip = video_clip(tmp_path, "forehand", knee_scale=0.3, seed=5)
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    server = Server(tmp_path / "data")
    try:
        with playwright_api.sync_playwright() as play:
            browser = play.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"])
            try:
                _flow(browser.new_page(viewport={"width": 1280, "height": 900}), server.url,
                      clip)
            finally:
                browser.close()
    finally:
        server.kill()


def _flow(page, url: str, clip: Path) -> None:
    page.goto(url + "/")
    page.fill("input[name=name]", "Tuesday juniors")
    page.click("text=Create class")
    page.fill("#add-session input[name=date]", "2026-12-15")
    page.fill("#add-session input[name=label]", "week 1")
    page.click("text=Add session")
    page.fill("#add-student input[name=name]", "Ana")
    page.click("text=Add student")
    page.wait_for_selector("#student-name")
    asked = []  # the status requests of the student page
    page.on("request", lambda request: asked.append(request.url)
            if "/api/" in request.url and request.method == "GET" else None)
    page.set_input_files(".drop input[type=file]", str(clip))
    done = page.wait_for_selector("li.clip[data-state=done]", timeout=120_000)
    # one request for all the page's clips (students/N/clips), never one per clip
    assert asked and all(u.split("/api/")[1].split("/")[2] == "students" and
                         u.endswith("/clips") for u in asked), asked
    assert done.eval_on_selector("progress", "p => p.value === p.max")
    assert "score" in done.inner_text()
    page.screenshot(path=str(ARTIFACTS / "upload.png"), full_page=True)
    done.eval_on_selector("a", "a => a.click()")
    page.wait_for_selector("#strokes")
    score = page.inner_text(".score-value")
    advice = page.inner_text(".advice li")
    assert 0 <= float(score) <= 100 and advice
    _check_video(page)
    page.screenshot(path=str(ARTIFACTS / "clip.png"), full_page=True)
    page.click("text=Ana")
    page.wait_for_selector("#trends svg")
    page.screenshot(path=str(ARTIFACTS / "student.png"), full_page=True)
    page.click("text=Tuesday juniors")
    page.wait_for_selector("#table1")
    header, row = page.inner_text("#table1").splitlines()[:2]  # one student, one clip
    table1 = dict(zip(header.split("\t"), row.split("\t")))
    assert table1["student"] == "Ana"  # the clip page rounds the score Table 1 gives to 0.1
    assert abs(float(table1["action_correction_score"]) - float(score)) <= 0.5
    page.screenshot(path=str(ARTIFACTS / "class.png"), full_page=True)


def _check_video(page) -> None:
    """The H.264 video decodes and plays, and a stroke's button seeks it."""
    page.wait_for_function("document.getElementById('video').readyState >= 2", timeout=20_000)
    page.evaluate("document.getElementById('video').play()")
    start = page.evaluate("document.getElementById('video').currentTime")
    page.wait_for_function(f"document.getElementById('video').currentTime > {start} + 0.2",
                           timeout=10_000)
    page.evaluate("document.getElementById('video').pause()")
    button = page.query_selector("button.stroke")
    target = float(button.get_attribute("data-seek"))
    page.evaluate("v => { v.currentTime = 0; }", page.query_selector("#video"))
    button.click()
    page.wait_for_function(f"Math.abs(document.getElementById('video').currentTime - {target})"
                           " < 0.5", timeout=10_000)
