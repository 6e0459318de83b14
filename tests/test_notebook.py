"""notebooks/coach_quickstart.ipynb runs top to bottom (nbclient) on the synthetic class it
builds itself, and shows what it promises: a score, Table 1 and Table 2."""

from pathlib import Path

import pytest

nbclient = pytest.importorskip("nbclient", reason="the dev extra installs nbclient")
nbformat = pytest.importorskip("nbformat", reason="the dev extra installs nbformat")

NOTEBOOK = Path(__file__).resolve().parents[1] / "notebooks" / "coach_quickstart.ipynb"


def _text(cell) -> str:
    parts = []
    for output in cell.get("outputs", []):
        parts.append(output.get("text", ""))
        parts.append(output.get("data", {}).get("text/plain", ""))
        assert output.get("output_type") != "error", output
    return "\n".join(parts)


def test_notebook_runs_top_to_bottom(tmp_path, monkeypatch):
    monkeypatch.setenv("TENNIS_COACH_NOTEBOOK_OUT", str(tmp_path / "out"))
    notebook = nbformat.read(NOTEBOOK, as_version=4)
    nbclient.NotebookClient(notebook, timeout=300, kernel_name="python3",
                            resources={"metadata": {"path": str(NOTEBOOK.parent)}}).execute()
    texts = [_text(c) for c in notebook.cells if c.cell_type == "code"]
    assert "action-correction score:" in "\n".join(texts)
    assert any("most_frequent_advice" in t or "action_correction_score" in t for t in texts)
    assert any("teaching_effect" in t for t in texts)
    assert any(c.get("outputs") and "image/png" in c.outputs[-1].get("data", {})
               for c in notebook.cells if c.cell_type == "code")  # the curves were drawn
    assert (tmp_path / "out" / "evaluation" / "report.html").is_file()
    assert not (NOTEBOOK.parent / "notebook_out").exists()
