"""Reports draw what was learned: each domain's hierarchy, one solved plan's tree per level and
the repairs of the learning run as diffs; a real browser opens the HTML report."""

from __future__ import annotations

import re
import shutil
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from budgets import BUDGET

import hddl
import vision2htn
from vision2htn.evaluation import Evaluation, ProblemStatus
from vision2htn.report import write_report

ROOT = Path(__file__).resolve().parent.parent
BW = ROOT / "examples" / "blocksworld"


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A run folder as ``vision2htn run`` leaves it: learn/ with two attempts, evaluation.json."""
    run = tmp_path_factory.mktemp("run")
    learn = run / "learn"
    (learn / "attempts").mkdir(parents=True)
    final = (BW / "domain.hddl").read_text()
    domain = hddl.parse_domain(final)
    first = domain.methods[0].name
    # the first attempt lacked a method and named another one differently
    flawed = re.sub(rf"\(:method\s+{re.escape(first)}\b", f"(:method {first}-draft", final, count=1)
    assert flawed != final
    (learn / "attempts" / "01-induction.domain.hddl").write_text(flawed)
    (learn / "attempts" / "02-repair.domain.hddl").write_text(final)
    (learn / "domain.hddl").write_text(final)
    problems = run / "problems"
    for level, names in (("basic", ("tower-of-three", "reverse-three")), ("hard", ())):
        (problems / level).mkdir(parents=True)
        for n in names:
            shutil.copy(BW / "problems" / "basic" / f"{n}.pddl", problems / level)
    ev = vision2htn.evaluate(learn / "domain.hddl", problems, tasks=BW / "tasks.pddl",
                             pddl_domain=BW / "domain.pddl", jobs=1, timeout=None,
                             max_nodes=BUDGET)
    ev.write(run / "evaluation.json")
    return run


def test_evaluation_records_verified_plans(run_dir: Path) -> None:
    ev = Evaluation.read(run_dir / "evaluation.json")
    solved = [r for r in ev.results if r.status is ProblemStatus.SOLVED]
    assert len(solved) == 2
    for r in solved:
        assert r.plan is not None
        plan = hddl.parse_plan(r.plan)
        assert len(plan.steps) == r.plan_length and plan.decompositions


def test_report_draws_hierarchy_plans_and_repairs(run_dir: Path) -> None:
    files = write_report(run_dir)
    md = files.markdown.read_text()
    html = files.html.read_text()
    assert "## Learned domains" in md
    views = sorted((run_dir / "views").glob("*.svg"))
    # the hierarchy, one plan (only basic has solved problems), one repair
    assert [v.name for v in views] == ["d01-01.svg", "d01-02.svg", "d01-03.svg"]
    for v in views:
        assert f"(views/{v.name})" in md
        ET.fromstring(v.read_text())
    domain = hddl.parse_domain(run_dir / "learn" / "domain.hddl")
    hier = views[0].read_text()
    for t in domain.tasks:
        assert f"<title>task {t.name} (" in hier
    for m in domain.methods:
        assert f"<title>method {m.name} (" in hier
    ev = Evaluation.read(run_dir / "evaluation.json")
    [shown] = [r for r in ev.results if r.status is ProblemStatus.SOLVED][:1]
    assert f"Plan for basic problem {shown.name}" in md
    plan_svg = views[1].read_text()
    assert shown.plan is not None
    for s in hddl.parse_plan(shown.plan).steps:
        assert f"{s.id}: {' '.join([s.name, *s.args])}" in plan_svg
    first = domain.methods[0].name
    assert "Repair 01-induction → 02-repair: tasks +0 -0 ~0; methods +1 -1 ~0" in md
    repair = views[2].read_text()
    assert f"method {first}-draft\nremoved" in repair and f"method {first}\nadded" in repair
    # the HTML page holds them inline, ids kept apart, and nothing outside the page
    assert html.count('<details class="view">') == 3
    ids = re.findall(r'\bid="([^"]+)"', html)
    assert len(ids) == len(set(ids))
    assert all(ref in ids for ref in re.findall(r'url\(#([^)]+)\)', html))
    assert "src=" not in html and not re.search(r'href="(?!#)', html)
    again = write_report(run_dir)
    assert again.html.read_text() == html


def _chromium() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser")


def test_browser_opens_the_report(run_dir: Path, tmp_path: Path) -> None:
    exe = _chromium()
    if exe is None:
        pytest.skip("headless Chromium is not installed (Debian: apt-get install chromium)")
    files = write_report(run_dir)
    # the views open: a browser shows collapsed <details>, so the page under test expands them
    page = tmp_path / "open.html"
    page.write_text(files.html.read_text().replace('<details class="view">',
                                                   '<details class="view" open>'))
    shot = tmp_path / "report.png"
    proc = subprocess.run(
        [exe, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
         f"--user-data-dir={tmp_path / 'profile'}", "--window-size=1280,4000",
         f"--screenshot={shot}", page.as_uri()],
        capture_output=True, text=True, timeout=600, check=False)
    assert proc.returncode == 0, proc.stderr[-2000:]
    data = shot.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
    assert (width, height) == (1280, 4000)
    # a page that drew something: far from a blank PNG of that size
    assert len(data) > 60_000
