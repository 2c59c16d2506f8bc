"""Every notebook in notebooks/ runs top to bottom (nbclient) and its key numbers are checked
(01 with its interactive 3D view saved as HTML).

Each notebook writes its key numbers to the JSON file named by ``JAXGRASP_NB_RESULTS``; the
kernel runs in the test's temporary folder, so files a notebook writes land there."""

from __future__ import annotations

import json
import math
import os
import re
from pathlib import Path

import nbformat
import pytest

from jaxgrasp.types import Search
from nbclient import NotebookClient

NOTEBOOKS = Path(__file__).resolve().parent.parent / "notebooks"


def _run(name: str, tmp_path) -> dict:
    nb = nbformat.read(NOTEBOOKS / name, as_version=4)
    out = tmp_path / "results.json"
    old = os.environ.get("JAXGRASP_NB_RESULTS")
    os.environ["JAXGRASP_NB_RESULTS"] = str(out)
    try:
        NotebookClient(nb, timeout=240, kernel_name="python3",
                       resources={"metadata": {"path": str(tmp_path)}}).execute()
    finally:
        if old is None:
            os.environ.pop("JAXGRASP_NB_RESULTS", None)
        else:
            os.environ["JAXGRASP_NB_RESULTS"] = old
    return json.loads(out.read_text())


def test_every_notebook_is_tested_and_stripped():
    names = sorted(p.name for p in NOTEBOOKS.glob("*.ipynb"))
    assert names == ["01_quickstart.ipynb", "02_sweep.ipynb", "03_verify.ipynb"]
    for n in names:
        nb = nbformat.read(NOTEBOOKS / n, as_version=4)
        for c in nb.cells:
            if c.cell_type == "code":
                assert not c.outputs and c.execution_count is None, f"{n}: outputs must be stripped"


def test_01_quickstart(tmp_path):
    r = _run("01_quickstart.ipynb", tmp_path)
    c = r["counts"]
    assert r["candidates"] == 300 * 12 == sum(c.values())
    assert c["ok"] > 0 and c["fingers_collide"] > 0
    # a 3 cm cylinder and an r1 = 4 cm gripper: the best grasp holds it along its axis, balanced
    # (the default ranking takes grasps within rank_sigma_tol_deg of the smallest sigma_s)
    assert r["best_sigma_deg"] < 1.0 + Search().rank_sigma_tol_deg
    assert r["axis_alignment"] > 0.9
    assert math.degrees(r["top5_sigma"][0]) == pytest.approx(r["best_sigma_deg"], abs=1e-9)  # top-5 starts at the best
    # the interactive view: world frame (the table horizontal at z = 0, the object on it), the hand's
    # palm box from its lowest pad (on the inner arc, below r1) behind the grasp centre, saved as
    # a self-contained HTML file holding every trace
    html = Path(r["html"])
    assert html.is_file() and html.is_relative_to(tmp_path)
    assert r["table_z"] == pytest.approx([0.0] * 4, abs=1e-6) and r["cloud_min_z"] > -1e-3
    from jaxgrasp.config import load_config
    from jaxgrasp.sim import HandGeometry

    cfg = load_config("grippers/lacquey_fetch")
    palm = HandGeometry.from_gripper(cfg.gripper_value(), cfg.sim).behind_shapes()[0]
    assert r["palm_behind"] == pytest.approx(palm.centre[2] - palm.size[2], abs=1e-6)  # float32 pose
    assert r["palm_behind"] < r["r1"]
    text = html.read_text()
    assert "plotly.js v" in text and not re.search(r"<script[^>]*\bsrc\s*=", text)
    for name in ("cloud", "ok (", "table", "two-layer cylinder", "palm", "wrist", "L1", "R2", "approach"):
        trace = next(t for t in r["traces"] if t.startswith(name))
        assert f'"name":"{trace}"' in text


def test_02_sweep(tmp_path):
    r = _run("02_sweep.ipynb", tmp_path)
    assert r["rows"] == 2 * 6 * 2 and len(r["n_ok"]) == 24
    assert r["compiles"] in (1, 2)  # 6 grippers x 2 increments per cloud: at most one compile per cloud
    # the 25 mm gripper cannot envelop a 30 mm cylinder: no feasible candidate for it on that object
    assert r["n_ok"][0] == 0 and r["n_ok"][1] == 0
    assert r["feasible_all"][0] is False and any(r["feasible_all"])
    assert r["feasible_all"][r["best_gripper"]] and r["worst_sigma_deg"] < 5.0
    assert r["best_r1"] >= 0.035 - 1e-6


def test_03_verify(tmp_path):
    r = _run("03_verify.ipynb", tmp_path)
    assert r["n_grasps"] == r["n_outcomes"] == 6
    assert r["points"] > 100
    assert all(math.isfinite(v) and 0 <= v <= 180 for v in r["sigma_deg"])  # in the default (centred) order
    assert set(r["success"]) <= {0.0, 1.0}
    from jaxgrasp.sim import OutcomeReason

    allowed = set(OutcomeReason.names())
    assert set(r["reasons"]) <= allowed
    assert all((s == 1.0) == (why == "ok") for s, why in zip(r["success"], r["reasons"]))
