"""The one uncertainty rule, as the terminal, the JSON and the report show it."""

from tennis_coach.analysis import AnalysisResult, StrokeResult
from tennis_coach.report.html_report import _stroke_table


def _result(probabilities: dict[str, float]) -> AnalysisResult:
    label, probability = max(probabilities.items(), key=lambda kv: kv[1])
    stroke = StrokeResult(0, 10, 20, 30, 0.33, 0.67, 1.0, label, probability, probabilities,
                          5.0, [])
    return AnalysisResult(source="clip.mp4", fps=30.0, n_frames=60, slow_motion=1.0,
                          handedness="right", model="m.skops", strokes=[stroke])


def test_an_unsure_stroke_names_its_two_likeliest_classes_everywhere():
    result = _result({"b_slice": 0.49, "b_volley": 0.35, "forehand": 0.16})
    stroke = result.strokes[0].to_dict()
    assert stroke["uncertain"] is True
    assert stroke["likeliest"] == [{"class": "b_slice", "probability": 0.49},
                                   {"class": "b_volley", "probability": 0.35}]
    assert "b_slice 49%   (uncertain: b_slice 49% or b_volley 35%)" in result.summary()
    assert "uncertain: b_slice 49% or b_volley 35%" in _stroke_table(result)


def test_a_sure_stroke_is_not_marked():
    result = _result({"forehand": 0.85, "f_volley": 0.1, "backhand": 0.05})
    assert result.strokes[0].to_dict()["uncertain"] is False
    assert "uncertain" not in result.summary() and "uncertain" not in _stroke_table(result)
    assert "(forehand 85%, f_volley 10%, backhand 5%)" in result.summary()
