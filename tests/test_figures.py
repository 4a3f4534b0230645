"""Figures: point plots per factor, PNG and SVG, deterministic bytes, a clear error without
matplotlib."""

from __future__ import annotations

import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from vision2htn.figures import FiguresUnavailable, matplotlib_available, write_figures
from vision2htn.stats import Observation


def _grid() -> list[Observation]:
    obs = []
    for domain in ("blocksworld", "overcooked"):
        for i, visual in enumerate(("null", "basic", "intermediate", "hard")):
            for tasks in ("withTask", "noTask"):
                for rep in range(2):
                    obs.append(Observation(
                        domain=domain, repetition=rep + 1,
                        factors={"tasks": tasks, "visual": visual, "model": "m1" if rep else "m2",
                                 "example": "noExample"},
                        n_tasks=3 + i + rep, n_methods=6 + 2 * i - rep,
                        success={"basic": 0.2 * i, "intermediate": 0.1 * rep,
                                 "hard": None if domain == "overcooked" else 0.0}))
    return obs


pytestmark = pytest.mark.skipif(not matplotlib_available(), reason="needs matplotlib")


def test_one_pair_of_figures_per_factor(tmp_path: Path) -> None:
    figs = write_figures(_grid(), tmp_path)
    assert [f.name for f in figs] == [
        "counts_tasks", "success_tasks", "counts_visual", "success_visual",
        "counts_model", "success_model", "counts_example", "success_example"]
    for f in figs:
        assert f.png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        root = ET.fromstring(f.svg.read_bytes())
        assert root.tag.endswith("svg")
        assert "mean ± sd" in f.title
    # the level names are on the axes
    svg = (tmp_path / "counts_visual.svg").read_text()
    assert svg.count("<g id=\"xtick_") >= 4


def test_deterministic_bytes(tmp_path: Path) -> None:
    a = write_figures(_grid(), tmp_path / "a", factors=["visual"])
    b = write_figures(list(reversed(_grid())), tmp_path / "b", factors=["visual"])
    assert len(a) == 2
    for fa, fb in zip(a, b, strict=True):
        assert fa.png.read_bytes() == fb.png.read_bytes()
        assert fa.svg.read_bytes() == fb.svg.read_bytes()
    svg = a[0].svg.read_text()
    assert "<dc:date>" not in svg and "Matplotlib v" not in svg


def test_empty_observations(tmp_path: Path) -> None:
    assert write_figures([], tmp_path) == []


def test_without_matplotlib(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    assert not matplotlib_available()
    with pytest.raises(FiguresUnavailable, match=r"pip install 'vision2htn\[plots\]'"):
        write_figures(_grid(), tmp_path)
