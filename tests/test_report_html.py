"""The analysis report page: self-contained, complete, escaped and parseable."""

from __future__ import annotations

import base64
import re
from dataclasses import replace
from html.parser import HTMLParser
from pathlib import Path

import pytest

from tennis_coach.analysis import analyze
from tennis_coach.cli import main
from tennis_coach.correction.key_positions import KEY_POSITIONS, METRICS
from tennis_coach.report.html_report import PLOT_CHAINS, report_html, write_report
from tennis_coach.synth import StrokeParams, render_stroke, write_clip

VOID_TAGS = {"meta", "img", "br", "hr", "link", "input"}


@pytest.fixture(scope="module")
def clip_paths(tmp_path_factory) -> dict[str, Path]:
    return write_clip(render_stroke(StrokeParams()), tmp_path_factory.mktemp("report") / "fh")


@pytest.fixture(scope="module")
def result(clip_paths):
    result = analyze(clip_paths["truth"])
    assert result.strokes and result.strokes[0].correction.scored
    assert result.strokes[0].correction.assessment.advice
    return result


@pytest.fixture(scope="module")
def page(result, tmp_path_factory) -> str:
    path = write_report(result, tmp_path_factory.mktemp("page") / "fh.report.html")
    return path.read_text(encoding="utf-8")


def with_correction(result, **changes):
    """`result` with its first stroke's correction, or that correction's assessment, changed."""
    stroke = result.strokes[0]
    correction = stroke.correction
    if isinstance(changes.get("assessment"), dict):
        changes["assessment"] = replace(correction.assessment, **changes["assessment"])
    return replace(result, strokes=[replace(stroke, correction=replace(correction, **changes))])


class TagChecker(HTMLParser):
    """Records every element and fails on a closing tag that does not match the open one."""

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.stack: list[str] = []
        self.seen: list[tuple[str, dict]] = []

    def handle_starttag(self, tag: str, attrs: list) -> None:
        self.seen.append((tag, dict(attrs)))
        if tag not in VOID_TAGS:
            self.stack.append(tag)

    def handle_endtag(self, tag: str) -> None:
        assert self.stack and self.stack[-1] == tag, f"</{tag}> closes <{self.stack[-1:]}>"
        self.stack.pop()


def parsed(page: str) -> TagChecker:
    checker = TagChecker()
    checker.feed(page)
    checker.close()
    return checker


def test_page_is_valid_html(page):
    checker = parsed(page)
    assert checker.stack == []
    tags = [tag for tag, _ in checker.seen]
    assert page.startswith("<!DOCTYPE html>")
    assert [tags.count(t) for t in ("html", "head", "body", "title")] == [1, 1, 1, 1]


def test_page_has_no_external_reference(page):
    assert "http://" not in page.lower() and "https://" not in page.lower()
    for tag, attrs in parsed(page).seen:
        assert tag not in ("script", "link", "iframe", "object")
        for name in ("src", "href"):
            assert attrs.get(name) is None or attrs[name].startswith("data:"), (tag, attrs)
    assert "url(" not in page and "@import" not in page


def test_page_has_run_details_scores_and_advice(page, result):
    stroke = result.strokes[0]
    assessment = stroke.correction.assessment
    for text in (Path(result.source).name, result.handedness, result.mode, result.reference,
                 stroke.label, f"{stroke.probability:.0%}", f"{assessment.score:.0f}/100"):
        assert text in page
    for joint, score in assessment.joint_scores.items():
        assert re.search(rf"<td>{joint}</td><td[^>]*>{score:.0f}</td>", page)
    for item in assessment.advice:
        assert f"<li>{item.message}</li>" in page


def test_page_has_one_png_plot_per_chain(page):
    chains = [attrs["data-chain"] for tag, attrs in parsed(page).seen if tag == "figure"]
    assert chains == list(PLOT_CHAINS)
    images = [(alt, data) for alt, data in re.findall(
        r'<img alt="([^"]*)" src="data:image/png;base64,([^"]+)"', page)
        if alt not in KEY_POSITIONS]
    assert len(images) == len(PLOT_CHAINS)
    for (alt, data), chain in zip(images, PLOT_CHAINS):
        assert alt.startswith(chain)
        png = base64.b64decode(data, validate=True)
        assert png.startswith(b"\x89PNG\r\n\x1a\n") and len(png) > 5000


def test_text_from_the_analysis_is_escaped(result):
    advice = result.strokes[0].correction.assessment.advice
    nasty = [replace(advice[0], message="<script>alert(1)</script> & bend")] + advice[1:]
    page = report_html(with_correction(replace(result, source="/x/<b>clip</b>.mp4"),
                                       assessment={"advice": nasty}))
    assert "<script>" not in page and "<b>clip" not in page
    assert "&lt;script&gt;alert(1)&lt;/script&gt; &amp; bend" in page
    assert "&lt;b&gt;clip&lt;/b&gt;.mp4" in page
    assert parsed(page).stack == []


def test_joints_left_out_are_listed_with_their_reason(result):
    why = "measured in only 12% of the stroke (joint hidden or pose unsure)"
    page = report_html(with_correction(result, assessment={"not_scored": {"left knee": why}}))
    assert "<h3>Not scored</h3>" in page and f"<li><b>left knee</b>: {why}</li>" in page


def test_stroke_not_scored_shows_its_reason_and_no_plot(result):
    reason = "no reference for class 'f_volley' in the library (it has serve)"
    page = report_html(with_correction(result, assessment=None, reason=reason, deviation=None))
    assert "not scored" in page and reason.replace("'", "&#x27;") in page
    assert "<img" not in page and "Joint scores" not in page


def test_no_stroke_says_so(result):
    page = report_html(replace(result, strokes=[]))
    assert "No stroke found" in page and parsed(page).stack == []


def test_analyze_report_option_writes_the_page(clip_paths, tmp_path, capsys):
    assert main(["analyze", str(clip_paths["truth"]), "-o", str(tmp_path), "--report"]) == 0
    [path] = tmp_path.glob("fh*.report.html")
    page = path.read_text(encoding="utf-8")
    assert page.count("<figure") == len(PLOT_CHAINS)
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def key_thumbnails(page: str) -> dict[str, bytes]:
    return {alt: base64.b64decode(data, validate=True) for alt, data in re.findall(
        r'<img alt="([^"]*)" src="data:image/png;base64,([^"]+)"', page) if alt in KEY_POSITIONS}


def test_key_positions_show_thumbnails_metrics_ranges_and_marks(page, result):
    thumbnails = key_thumbnails(page)
    inside = [k.position for k in result.strokes[0].correction.key_positions if k.frame is not None]
    assert set(thumbnails) == set(inside) and "contact" in thumbnails
    assert all(png.startswith(b"\x89PNG\r\n\x1a\n") for png in thumbnails.values())
    assert page.count('class="keypos"') == len(KEY_POSITIONS)
    assert page.count('<span class="swatch" style="background:') >= len(METRICS) * len(inside)
    marks = {m.mark for k in result.strokes[0].correction.key_positions for m in k.metrics}
    assert marks <= {"green", "amber", "red", "unknown"} and marks - {"unknown"}


def test_report_without_video_reads_the_key_frames_from_the_clip(clip_paths, tmp_path):
    assert main(["analyze", str(clip_paths["video"]), "-o", str(tmp_path), "--report",
                 "--quiet", "--right-handed"]) == 0
    [path] = tmp_path.glob("*.report.html")
    thumbnails = key_thumbnails(path.read_text(encoding="utf-8"))
    assert "contact" in thumbnails
    import cv2
    import numpy as np

    image = cv2.imdecode(np.frombuffer(thumbnails["contact"], np.uint8), cv2.IMREAD_COLOR)
    assert image.shape[0] == 220 and image.std() > 20  # the clip's frame, not a blank canvas
    assert not list(tmp_path.glob("*.mp4"))  # no --video asked
