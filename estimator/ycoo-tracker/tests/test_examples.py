"""The examples the documentation shows run: the README's and docs/python.md's first Python
block (the ten-line example), and bench/peers/stonesoup_adapter.py on the first scans."""

import json
import re
import subprocess
import sys

import pytest

from conftest import ROOT, require


def first_python_block(path):
    text = path.read_text()
    m = re.search(r"```python\n(.*?)```", text, re.S)
    assert m, f"{path}: no ```python block"
    return m.group(1)


@pytest.mark.parametrize("doc", ["README.md", "docs/python.md"])
def test_the_ten_line_example_runs(doc):
    code = first_python_block(ROOT / doc)
    assert len(code.strip().splitlines()) <= 12, f"{doc}: the example grew"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    # It prints the two cars' ids, positions and speeds.
    assert re.search(r"ids \[1 2\]", r.stdout), r.stdout


def test_the_readme_and_the_chapter_show_the_same_example():
    assert first_python_block(ROOT / "README.md") == first_python_block(ROOT / "docs/python.md")


def test_the_stone_soup_comparison_script_runs(estimator_bin, tmp_path):
    require("stonesoup")
    require("matplotlib")
    png, out = tmp_path / "cmp.png", tmp_path / "cmp.json"
    r = subprocess.run([sys.executable, str(ROOT / "bench/peers/stonesoup_adapter.py"),
                        "--estimator", str(estimator_bin), "--max-scans", "60",
                        "--plot", str(png), "--json", str(out)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert png.stat().st_size > 10_000
    summary = json.loads(out.read_text())
    assert summary["scans"] == 60
    for name in ("stonesoup-jpda", "ycoo"):
        res = summary["results"][name]
        assert res["median_s_per_scan"] > 0 and res["mean_gospa_m"] >= 0
    assert "ycoo / Stone Soup JPDA GOSPA" in r.stdout
