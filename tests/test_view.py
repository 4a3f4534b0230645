"""Views (hddl.view): the hierarchy, plan and diff SVGs, notebook reprs and ``hddl view``.

The SVG is checked as XML (xml.etree): well-formed, one node per task/method/action with the
declaration on hover, the validator's findings as classes, the same bytes for the same input
(also across processes with different hash seeds), and the pure layout on every IPC domain.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

import hddl
import hddl.view as view
from hddl.cli import main
from tests.conftest import ROOT, corpora_root, require_corpora

FIX = Path(__file__).parent / "fixtures" / "view"
DOMAIN = FIX / "flawed-domain.hddl"
PROBLEM = FIX / "flawed-problem.hddl"
PLAN = FIX / "flawed.plan"
NS = "{http://www.w3.org/2000/svg}"


def nodes(svg: str) -> dict[str, tuple[str, str]]:
    """Drawn nodes: first hover line -> (classes, the whole hover text)."""
    root = ET.fromstring(svg)
    out: dict[str, tuple[str, str]] = {}
    for g in root.iter(f"{NS}g"):
        cls = g.get("class", "")
        if not cls.startswith("node"):
            continue
        title = g.find(f"{NS}title")
        if title is None or title.text is None:
            continue
        out[title.text.splitlines()[0]] = (cls, title.text)
    return out


def heads(domain: hddl.Domain) -> list[str]:
    """The first hover line the hierarchy view gives each declaration."""
    def ps(params: tuple[hddl.Parameter, ...]) -> str:
        return " ".join(repr(p) for p in params)

    return ([f"task {t.name} ({ps(t.parameters)})" for t in domain.tasks]
            + [f"method {m.name} ({ps(m.parameters)})" for m in domain.methods]
            + [f"action {a.name} ({ps(a.parameters)})" for a in domain.actions])


def test_hierarchy_names_every_declaration_and_marks_findings() -> None:
    d = hddl.parse_domain(DOMAIN)
    svg = view.hierarchy(d).svg
    got = nodes(svg)
    for h in heads(d):
        assert h in got, h
    cls = {h.split(" ")[1]: c for h, (c, _) in got.items()}
    assert "root" in cls["root-stack"].split()
    assert "unused" in cls["polish"].split()  # H601
    assert "unrefinable" in cls["stuck"].split()  # H603
    assert "unrefinable" not in cls["move"] and "root" not in cls["move"]
    # hover: an action's precondition and effect, a method's precondition and ordering
    tips = {h.split(" ")[1]: t for h, (_, t) in got.items()}
    assert "precondition: (holding ?b)" in tips["polish"] and "effect: (clear ?b)" in tips["polish"]
    assert "warning[H601]" in tips["polish"]
    assert "ordering: (< s1 s2)" in tips["m-move-done"]
    assert "precondition: (clear ?b)" in tips["m-move-done"]
    assert "methods: m-move-again, m-move-done, m-move-base" in tips["move"]
    # recursion (move -> m-move-again -> move, stuck -> m-stuck -> stuck) as back edges
    root = ET.fromstring(svg)
    back = [p for p in root.iter(f"{NS}path") if "back" in (p.get("class") or "").split()]
    assert len(back) >= 1 + 2  # the legend's sample and the two recursive methods


def test_problem_roots_and_truncation() -> None:
    d = hddl.parse_domain(DOMAIN)
    p = hddl.parse_problem(PROBLEM)
    got = nodes(view.hierarchy(d, problem=p).svg)
    assert "root" in got["task root-stack (?b - block)"][0].split()
    small = view.hierarchy(d, max_nodes=4).svg
    assert len(nodes(small)) == 4 and "showing 4 of 11 nodes" in small
    assert "task root-stack (?b - block)" in nodes(small)  # breadth-first from the roots


def test_deterministic_across_processes(tmp_path: Path) -> None:
    code = ("import hashlib, sys, hddl, hddl.view as v; d = hddl.parse_domain(sys.argv[1]);"
            "p = hddl.parse_plan(sys.argv[2]); o = hddl.parse_domain(sys.argv[3]);"
            "print(hashlib.sha256((v.hierarchy(d).svg + v.plan_tree(p, domain=d).svg"
            " + v.diff(o, d).svg).encode()).hexdigest())")
    old = tmp_path / "old.hddl"
    old.write_text(DOMAIN.read_text().replace("m-move-base", "m-move-first"))
    digests = set()
    for seed in ("1", "2"):
        env = {**os.environ, "PYTHONHASHSEED": seed}
        out = subprocess.run([sys.executable, "-c", code, str(DOMAIN), str(PLAN), str(old)],
                             capture_output=True, text=True, timeout=600, env=env, check=True)
        digests.add(out.stdout.strip())
    d = hddl.parse_domain(DOMAIN)
    here = hashlib.sha256((view.hierarchy(d).svg + view.plan_tree(hddl.parse_plan(PLAN), domain=d).svg
                           + view.diff(hddl.parse_domain(old), d).svg).encode()).hexdigest()
    assert digests == {here}


def test_plan_tree_marks_failed_and_inserted_steps() -> None:
    d = hddl.parse_domain(DOMAIN)
    plan = hddl.parse_plan(PLAN)
    report = hddl.verify(d, hddl.parse_problem(PROBLEM), plan)
    assert view.failed_ids(plan, report) == {2}
    svg = view.plan_tree(plan, domain=d, report=report, inserted={1}).svg
    got = nodes(svg)
    step = {h.split(" ")[1]: c for h, (c, _) in got.items() if h.startswith("step")}
    assert step == {"0": "node step action", "1": "node step action inserted",
                    "2": "node step action failed"}
    # every step and decomposition line is drawn; the loose step under its own group
    assert "3: root-stack a  → m-stack" in svg and "4: move a  → m-move-base" in svg
    assert "not in the decomposition" in svg
    tip = got["step 0 (position 1 of 3): (pick a)"][1]
    assert "precondition: (clear ?b)" in tip


def test_plan_tree_hostile_plans() -> None:
    # a cycle and an undefined id in the decomposition, a repeated reference
    text = "==>\n0 a\nroot 1\n1 t -> m 2 0\n2 u -> m2 1 9\n<==\n"
    svg = view.plan_tree(hddl.parse_plan(text)).svg
    got = nodes(svg)
    assert got["id 9 is referenced but not defined"][0] == "node failed"
    assert sum(1 for h in got if h.startswith("1:")) == 1  # drawn once
    # a deep decomposition (recursion in the plan) renders without the recursion limit
    n = 3000
    lines = ["==>", "0 a", "root 1"]
    lines += [f"{i} t -> m {i + 1}" for i in range(1, n)] + [f"{n} t -> m 0", "<=="]
    deep = view.plan_tree(hddl.parse_plan("\n".join(lines))).svg
    assert len(nodes(deep)) == n + 2  # root group, n tasks, one step
    # a plain action sequence, and the small (notebook) version of a long one
    seq = "==>\n" + "".join(f"{i} a x{i}\n" for i in range(100)) + "<==\n"
    small = view.plan_tree(hddl.parse_plan(seq), max_steps=10).svg
    assert len([h for h in nodes(small) if h.startswith("step")]) == 10
    assert "showing 10 of 100 steps" in small


def test_deep_and_wide_domains() -> None:
    n = 1500
    parts = ["(define (domain deep)"]
    parts += [f"(:task t{i} :parameters ())" for i in range(n)]
    parts += [f"(:method m{i} :parameters () :task (t{i}) :ordered-subtasks (t{i + 1}))"
              for i in range(n - 1)]
    parts += [f"(:method m{n - 1} :parameters () :task (t{n - 1}) :ordered-subtasks (a))",
              "(:action a :parameters ()))"]
    svg = view.hierarchy(hddl.parse_domain("\n".join(parts))).svg
    assert len(nodes(svg)) == 2 * n + 1
    # control characters in names cannot break the XML
    d = hddl.Domain("odd\x01<&>", tasks=(hddl.Task('t"\x02'),))
    ET.fromstring(view.hierarchy(d).svg)


def test_diff_view() -> None:
    old = hddl.parse_domain(DOMAIN)
    text = DOMAIN.read_text()
    text = text.replace(":ordering (and (< s1 s2))", ":ordering (and (< s2 s1))")
    text = text.replace("(:action polish", "(:action shine")
    text = text.replace("(:task stuck :parameters (?b - block))", "")
    text = text.replace("""  (:method m-stuck :parameters (?b - block)
    :task (stuck ?b)
    :ordered-subtasks (stuck ?b))""", "")
    text = text.replace("(s2 (stuck ?b))", "(s2 (pick ?b))")
    new = hddl.parse_domain(text)
    d = view.diff_domains(old, new)
    assert d.of("task", "removed") == ["stuck"]
    assert d.of("method", "removed") == ["m-stuck"]
    assert d.of("action", "added") == ["shine"] and d.of("action", "removed") == ["polish"]
    [changed] = [c for c in d.changes if c.status == "changed"]
    assert (changed.name, changed.parts) == ("m-move-done", ("subtasks", "ordering"))
    v = view.diff(old, new)
    got = {h: c for h, (c, _) in nodes(v.svg).items()}
    assert got["task stuck"] == "node task removed" and got["action shine"] == "node action added"
    assert got["method m-move-done"] == "node method changed"
    assert "<td>m-move-done</td>" not in v.extra_html and "m-move-done" in v.extra_html
    assert view.diff_domains(old, old).unchanged


def test_notebook_reprs_and_text_reprs_unchanged() -> None:
    d = hddl.parse_domain(DOMAIN)
    assert repr(d).startswith("Domain(flawed: 1 types")
    html = d._repr_html_()  # type: ignore[attr-defined]
    assert "<svg" in html and ET.fromstring(d._repr_svg_())  # type: ignore[attr-defined]
    plan = hddl.parse_plan(PLAN)
    assert "<svg" in plan._repr_html_()  # type: ignore[attr-defined]
    r = hddl.validate(DOMAIN)
    table = r._repr_html_()  # type: ignore[attr-defined]
    assert "H603" in table and "error(s)" in table
    assert view.report_html(r, limit=1).count("<tr>") == 2 and "more" in view.report_html(r, limit=1)
    # a big domain is drawn small by default
    parts = ["(define (domain wide)"] + [f"(:action a{i} :parameters ())" for i in range(200)]
    wide = hddl.parse_domain("\n".join(parts) + ")")
    assert len(nodes(wide._repr_svg_())) == view.NOTEBOOK_NODES  # type: ignore[attr-defined]


def test_import_hddl_stays_light() -> None:
    # the reprs are attached to the classes, `hddl view`'s argument parser is built with every
    # `hddl` command: neither may load the drawing code
    code = ("import sys, hddl, hddl.view.command; d = hddl.Domain('x'); d._repr_html_;"
            "print(sorted(m for m in ('networkx', 'xml.etree', 'hddl.view.hierarchy_view')"
            " if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=600, check=True, cwd=ROOT)
    assert out.stdout.strip() == "[]"


def test_cli_view(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    svg = tmp_path / "d.svg"
    assert main(["view", str(DOMAIN), "-o", str(svg)]) == 0
    assert set(heads(hddl.parse_domain(DOMAIN))) <= set(nodes(svg.read_text()))
    page = tmp_path / "p.html"
    assert main(["view", str(DOMAIN), "--problem", str(PROBLEM), "--plan", str(PLAN),
                 "-o", str(page)]) == 0
    text = page.read_text()
    assert text.startswith("<!DOCTYPE html>") and "H917" in text and text.count("<svg") == 2
    old = tmp_path / "old.hddl"
    old.write_text(DOMAIN.read_text().replace("(:action polish", "(:action rub"))
    diff = tmp_path / "diff.html"
    assert main(["view", str(DOMAIN), "--diff", str(old), "-o", str(diff)]) == 0
    assert "polish" in diff.read_text() and "rub" in diff.read_text()
    capsys.readouterr()
    # bad input: a clear message with file and line, exit 2, no traceback
    bad = tmp_path / "bad.hddl"
    bad.write_text("(define (domain d)\n  (:task t :parameters (?x)\n")
    assert main(["view", str(bad), "-o", str(tmp_path / "x.svg")]) == 2
    err = capsys.readouterr().err
    assert f"{bad}:" in err and "Traceback" not in err
    assert main(["view", str(DOMAIN), "-o", str(tmp_path / "x.png")]) == 2
    assert "must end in .svg or .html" in capsys.readouterr().err
    assert main(["view", str(tmp_path / "missing.hddl"), "-o", str(svg)]) == 2
    assert not (tmp_path / "x.svg").exists()


def test_dot_layout_when_installed() -> None:
    if not view.dot_available():
        with pytest.raises(view.LayoutError, match="not installed"):
            view.hierarchy(hddl.parse_domain(DOMAIN), layout="dot")
        pytest.skip("Graphviz 'dot' is not installed: the optional layout was not exercised")
    svg = view.hierarchy(hddl.parse_domain(DOMAIN), layout="dot").svg
    assert set(heads(hddl.parse_domain(DOMAIN))) <= set(nodes(svg))


# ----------------------------------------------------------------------------------------------
# every IPC 2020 domain


def _domains() -> list[object]:
    root = corpora_root()
    if root is None:
        return [pytest.param(None, id="no-corpora")]
    files = sorted(p for p in (root / "ipc2020").rglob("*.hddl") if "domain" in p.name)
    return [pytest.param(str(p.relative_to(root)), id=str(p.relative_to(root / "ipc2020")))
            for p in files]


@pytest.mark.corpus
@pytest.mark.parametrize("rel", _domains())
def test_ipc_domain_renders(rel: str | None) -> None:
    root = require_corpora()
    assert rel is not None
    d = hddl.parse_domain(root / rel)
    svg = view.hierarchy(d).svg
    got = nodes(svg)  # well-formed XML
    missing = [h for h in heads(d) if h not in got]
    # a duplicate declaration (the validator's H10x) is drawn once
    dupes = {h for h in heads(d) if heads(d).count(h) > 1}
    assert not [h for h in missing if h not in dupes]


def _doc_commands(doc: Path) -> list[str]:
    return [line[2:] for line in doc.read_text().splitlines() if line.startswith("$ hddl ")]


@pytest.mark.parametrize("doc", ["view.md", "editor.md"])
def test_docs_commands_run_as_written(doc: str, tmp_path: Path) -> None:
    """The ``$ hddl ...`` lines of the docs, run in a folder with a domain and a problem."""
    import shlex

    shutil.copy(DOMAIN, tmp_path / "domain.hddl")
    shutil.copy(PROBLEM, tmp_path / "p01.hddl")
    commands = _doc_commands(ROOT / "docs" / doc)
    assert commands
    for line in commands:
        argv = shlex.split(line)
        out = subprocess.run([sys.executable, "-m", *argv], cwd=tmp_path, capture_output=True,
                             text=True, timeout=300)
        assert out.returncode == 0, (line, out.stderr[-2000:])
    if doc == "view.md":
        ET.fromstring((tmp_path / "domain.svg").read_text())
        assert "<svg" in (tmp_path / "p01.html").read_text()
        assert "no task, method or action changed" in (tmp_path / "same.html").read_text()


def test_undeclared_subtasks_are_drawn() -> None:
    """A learned domain's method that names a task nobody declared points at a marked leaf."""
    d = hddl.load(DOMAIN.read_text().replace("(t2 (finish))", "(t2 (finsh))"), kind="domain").node
    assert isinstance(d, hddl.Domain)
    got = nodes(view.hierarchy(d).svg)
    cls, tip = got["undeclared finsh: no task or action of that name"]
    assert cls == "node action missing failed" and "used by m-stack" in tip
    assert "undeclared subtask" in view.hierarchy(d).svg
