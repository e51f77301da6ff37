"""The documentation's examples run, and print the numbers the docs quote."""

import re
import runpy
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "docs" / "examples"


def run_example(name, capsys):
    runpy.run_path(str(EXAMPLES / name), run_name="__main__")
    return capsys.readouterr().out


def test_ex01_paper_dispersion(capsys):
    out = run_example("ex01_paper_dispersion.py", capsys)
    edge = float(re.search(r"gap edge with it: (\d+) Hz", out).group(1))
    kts = float(re.search(r"fitted to 1870 Hz: ([\d.e+]+) N/m", out).group(1))
    assert abs(edge - 3880) <= 10 and abs(kts / 2.36e6 - 1) < 0.01
    assert "ZGV point: k = 0.40" in out


@pytest.mark.gmsh
def test_ex02_magnet_modes(capsys):
    out = run_example("ex02_magnet_modes.py", capsys)
    first = float(out.split()[0])
    assert abs(first / 3400 - 1) < 3e-3  # the tall preset's first flexural mode (coarse mesh)
    edge = float(re.search(r"gap edge (\d+) Hz", out).group(1))
    assert 1500 < edge < 2300


def test_ex03_scene(capsys):
    import femgran as fg

    out = run_example("ex03_scene.py", capsys)
    assert "finite elements: none" in out
    printed = [tuple(map(float, m)) for m in re.findall(r"\[(\d+), (\d+)\]", out.split("horizontal gaps")[1])]
    # the scene's gaps are the rigid-substrate solver's, both planes solved independently
    ref = fg.analyse_dispersion(fg.bead_chain_cell(fg.paper_setup(Kt_S=2.36e6))).gaps["horizontal"]
    assert [(round(lo), round(hi)) for lo, hi in ref] == [(round(lo), round(hi)) for lo, hi in printed]
    att = float(re.search(r"least attenuation ([\d.]+) Np/cell, 2 roots", out).group(1))
    assert att > 0.1  # inside a gap no root propagates
