"""The example notebook runs from top to bottom (nbclient, a real kernel),
so it never rots, and says what it should."""
import json
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def test_the_example_notebook_runs_and_shows_its_numbers_and_pictures():
    path = EXAMPLES / "a-duckiebot-day.ipynb"
    nb = nbformat.read(path, as_version=4)
    nbclient.NotebookClient(nb, timeout=300, kernel_name="python3", resources={"metadata": {"path": str(EXAMPLES)}}).execute()
    text, images = "", 0
    for cell in nb.cells:
        for out in cell.get("outputs", []):
            assert out.get("output_type") != "error", out
            text += out.get("text", "") + json.dumps(out.get("data", {}).get("text/plain", ""))
            images += "image/png" in out.get("data", {})
    # The fixture's drive: the preset 57 mm off at the end, the clock 0.9 s.
    assert "clock offset 0.899 s; final error 56.8 mm" in text, text
    assert "wheel_radius_right" in text and "calibrated (in-sample)" in text, text
    assert images == 1
