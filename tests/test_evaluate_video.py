"""Video clips in a batch: one pose model per worker process, loaded once and restarted per
clip, and every clip's analysis identical to `tennis_coach.analyze` with a fresh model."""

import json

import pandas as pd

import tennis_coach
from tennis_coach.evaluation.store import ClipStore
from tennis_coach.evaluation.synthetic import LIBRARY_NAME, write_synthetic_class


def _differences(a, b, path=""):
    """The paths where two JSON values differ, with both values."""
    if isinstance(a, dict) and isinstance(b, dict):
        return [d for k in sorted(set(a) | set(b))
                for d in _differences(a.get(k), b.get(k), f"{path}.{k}")]
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        return [d for i, (x, y) in enumerate(zip(a, b)) for d in _differences(x, y, f"{path}[{i}]")]
    return [] if a == b else [(path, a, b)]


def test_one_pose_model_per_worker_and_the_same_analysis_as_alone(tmp_path):
    roster = write_synthetic_class(tmp_path / "class", n_students=1, video=True,
                                   one_session_students=0)
    library = roster.parent / LIBRARY_NAME
    result = tennis_coach.evaluate(roster, tmp_path / "out", workers=1, reference=library)
    assert len(result.computed) == 2 and (result.clips.status == "ok").all()
    store = ClipStore(tmp_path / "out")
    records = [store.get(key) for key in result.computed]
    assert [r["pose_models_loaded"] for r in records] == [1, 1]
    assert len({r["worker_pid"] for r in records}) == 1
    for record in records:
        alone = tennis_coach.analyze(record["clip"], handedness="right", reference=library,
                                     stroke_class="forehand")
        expected = json.loads(json.dumps(alone.to_dict()))
        assert record["analysis"] == expected, _differences(record["analysis"], expected)[:5]
    entries = pd.read_csv(roster)
    assert list(entries["clip"].str.endswith(".mp4")) == [True, True]
