"""Reports of a run folder: Markdown and a self-contained HTML page.

Works on the folder of ``vision2htn experiment`` (``cells/*/result.json``), of
``vision2htn evaluate-dir`` (``observations.json`` and ``evaluations/``) and of
``vision2htn evaluate`` (``evaluation.json``).  The tables are the study's: mean ± sd per factor
level (its Table 1, with Mann–Whitney U tests between the levels) and self-applicability versus
generality (its Table 2); then the figures, the per-domain results and the failures.  The HTML
page embeds its figures as inline SVG, so it is one file that can be mailed around; the Markdown
links the PNG files in ``figures/``.

>>> files = write_report("runs/study")  # doctest: +SKIP
>>> files.html.name  # doctest: +SKIP
'report.html'
"""

from __future__ import annotations

import html
import json
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from .config import FACTORS, LEVELS
from .evaluation import Evaluation, ProblemResult, atomic_write_text
from .experiment import Manifest, load_cell_results, load_observations
from .figures import FigureFile, FiguresUnavailable, write_figures
from .stats import (
    DISTANCE_METRICS,
    METRIC_LABELS,
    METRICS,
    Analysis,
    MannWhitneyRow,
    Observation,
    analyze,
)

__all__ = ["ReportError", "ReportFiles", "build_report", "write_report"]


class ReportError(ValueError):
    """The folder holds nothing to report on."""


@dataclass(frozen=True, slots=True)
class ReportFiles:
    markdown: Path
    html: Path
    figures: list[FigureFile]
    notes: list[str]


# ----------------------------------------------------------------------------------------------
# a tiny document model rendered to both formats


@dataclass(slots=True)
class _Table:
    header: list[str]
    rows: list[list[str]]
    caption: str = ""


@dataclass(slots=True)
class _View:
    """A drawing of hddl.view, written to ``views/<name>.svg`` (linked from the Markdown,
    inline in the HTML)."""

    title: str
    svg: Path


@dataclass(slots=True)
class _Section:
    title: str
    level: int = 2
    paragraphs: list[str] = field(default_factory=list)
    tables: list[_Table] = field(default_factory=list)
    figures: list[FigureFile] = field(default_factory=list)
    views: list[_View] = field(default_factory=list)


def _fmt(v: float | None, digits: int = 2) -> str:
    return "–" if v is None else f"{v:.{digits}f}"


def _pm(mean: float | None, sd: float | None, digits: int = 2) -> str:
    if mean is None:
        return "–"
    if sd is None:  # a single value has no sample sd
        return f"{mean:.{digits}f}"
    return f"{mean:.{digits}f} ± {sd:.{digits}f}"


def _p(p: float | None) -> str:
    if p is None:
        return "–"
    return "<0.001" if p < 0.001 else f"{p:.3f}"


def _md_escape(s: str) -> str:
    return s.replace("|", "\\|").replace("\n", " ")


def _md_table(t: _Table) -> str:
    lines = []
    if t.caption:
        lines.append(f"*{t.caption}*\n")
    lines.append("| " + " | ".join(_md_escape(h) for h in t.header) + " |")
    lines.append("|" + "|".join("---" for _ in t.header) + "|")
    lines.extend("| " + " | ".join(_md_escape(c) for c in row) + " |" for row in t.rows)
    return "\n".join(lines)


def _html_table(t: _Table) -> str:
    cap = f"<caption>{html.escape(t.caption)}</caption>" if t.caption else ""
    head = "".join(f"<th>{html.escape(h)}</th>" for h in t.header)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in row) + "</tr>"
                   for row in t.rows)
    return f"<table>{cap}<thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def _inline_svg(path: Path, prefix: str) -> str:
    """An SVG file ready to sit in an HTML body: no XML prolog or doctype, and its ids
    prefixed, so that several figures in one page cannot capture each other's references."""
    text = path.read_text(encoding="utf-8")
    text = re.sub(r"^\s*<\?xml[^>]*\?>\s*", "", text)
    text = re.sub(r"<!DOCTYPE[^>]*>\s*", "", text, flags=re.S)
    ids = set(re.findall(r'\bid="([^"]+)"', text))
    if not ids:
        return text

    def ref(m: re.Match[str]) -> str:
        name = m.group(2)
        return f"{m.group(1)}{prefix}-{name}" if name in ids else m.group(0)

    text = re.sub(r'(\bid=")([^"]+)', ref, text)
    text = re.sub(r'(href="#)([^"]+)', ref, text)
    return re.sub(r"(url\(#)([^)]+)", ref, text)


_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;margin:2em auto;
max-width:70em;padding:0 1em;color:#222;line-height:1.4}
table{border-collapse:collapse;margin:1em 0;font-size:.9em}
th,td{border:1px solid #ccc;padding:.25em .6em;text-align:left;vertical-align:top}
th{background:#f2f2f2}caption{text-align:left;font-style:italic;padding:.3em 0}
figure{margin:1.5em 0}figure svg{max-width:100%;height:auto}
figcaption{font-style:italic;color:#555}code{background:#f5f5f5;padding:0 .2em}
details.view{margin:.6em 0}details.view summary{cursor:pointer;font-weight:600}
div.view{overflow:auto;max-height:48em;border:1px solid #ddd;padding:.3em;margin-top:.3em}
"""


def _render_md(title: str, sections: Sequence[_Section], base: Path) -> str:
    out = [f"# {title}", ""]
    for s in sections:
        out += ["#" * s.level + " " + s.title, ""]
        for p in s.paragraphs:
            out += [p, ""]
        for t in s.tables:
            out += [_md_table(t), ""]
        for f in s.figures:
            rel = f.png.relative_to(base) if f.png.is_relative_to(base) else f.png
            out += [f"![{f.title}]({rel.as_posix()})", "", f"*{f.title}*", ""]
        for v in s.views:
            rel = v.svg.relative_to(base) if v.svg.is_relative_to(base) else v.svg
            out += [f"![{_md_escape(v.title)}]({rel.as_posix()})", ""]
    return "\n".join(out).rstrip() + "\n"


def _render_html(title: str, sections: Sequence[_Section]) -> str:
    body: list[str] = [f"<h1>{html.escape(title)}</h1>"]
    for s in sections:
        body.append(f"<h{s.level}>{html.escape(s.title)}</h{s.level}>")
        for p in s.paragraphs:
            body.append(f"<p>{_inline_md(p)}</p>")
        for t in s.tables:
            body.append(_html_table(t))
        for f in s.figures:
            body.append(f"<figure>{_inline_svg(f.svg, f.name)}<figcaption>{html.escape(f.title)}"
                        "</figcaption></figure>")
        for v in s.views:
            # collapsed: an experiment has many domains; the summary keeps the page short
            body.append(f"<details class=\"view\"><summary>{html.escape(v.title)}</summary>"
                        f"<div class=\"view\">{_inline_svg(v.svg, 'v-' + v.svg.stem)}</div>"
                        "</details>")
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<title>{html.escape(title)}</title><style>{_CSS}</style></head><body>\n"
            + "\n".join(body) + "\n</body></html>\n")


def _inline_md(text: str) -> str:
    """``code`` and **bold** of our own paragraphs, everything else escaped."""
    out = html.escape(text)
    out = re.sub(r"`([^`]+)`", r"<code>\1</code>", out)
    return re.sub(r"\*\*([^*]+)\*\*", r"<strong>\1</strong>", out)


# ----------------------------------------------------------------------------------------------
# the tables


def _descriptive_tables(a: Analysis, metrics: Sequence[str]) -> list[_Table]:
    tables = []
    for factor, _levels in a.factors.items():
        rows = []
        by = {(r.domain, r.level, r.metric): r for r in a.descriptive if r.factor == factor}
        for domain in a.domains:
            for level in a.factors[factor]:
                cells = [by.get((domain, level, m)) for m in metrics]
                n = max((c.n for c in cells if c is not None), default=0)
                if n == 0:
                    continue
                rows.append([domain, level, str(n)]
                            + [_pm(c.mean, c.sd) if c else "–" for c in cells])
        tables.append(_Table(["domain", factor, "n"] + [METRIC_LABELS[m] for m in metrics],
                             rows, caption=f"Mean ± sd by {factor}"))
    return tables


def _test_cell(r: MannWhitneyRow, n_a: int, n_b: int) -> str:
    if r.u is None:
        return "–"
    text = f"U={r.u:g}, p={_p(r.p)}{r.mark}"
    if (r.n_a, r.n_b) != (n_a, n_b):
        text += f" (n={r.n_a}/{r.n_b})"
    return text


def _test_tables(a: Analysis, metrics: Sequence[str]) -> list[_Table]:
    tables = []
    for factor, levels in a.factors.items():
        if len(levels) < 2:
            continue
        by: dict[tuple[str, str, str], dict[str, MannWhitneyRow]] = {}
        for r in a.tests:
            if r.factor == factor:
                by.setdefault((r.domain, r.level_a, r.level_b), {})[r.metric] = r
        rows = []
        for (domain, la, lb), per in by.items():
            first = per.get(metrics[0]) or next(iter(per.values()))
            rows.append([domain, f"{la} vs {lb}", str(first.n_a), str(first.n_b)]
                        + [_test_cell(per[m], first.n_a, first.n_b) if m in per else "–"
                           for m in metrics])
        tables.append(_Table(["domain", factor, "n₁", "n₂"] + [METRIC_LABELS[m] for m in metrics],
                             rows, caption=f"Mann–Whitney U tests between levels of {factor} "
                                           "(two-sided; * p < 0.05, ** p < 0.01)"))
    return tables


def _applicability_table(a: Analysis) -> _Table:
    rows = [[r.domain, r.visual, str(r.n), _pm(r.self_mean, r.self_sd),
             _pm(r.general_mean, r.general_sd)] for r in a.applicability]
    return _Table(["domain", "visual input", "n", "self-applicability", "generality"], rows,
                  caption="Success on the problem set of the visual input's level "
                          "(self-applicability) and on the other levels (generality), mean ± sd")


def _observation_table(obs: Sequence[Observation]) -> _Table:
    factors = [f for f in FACTORS if any(f in o.factors for o in obs)]
    with_distance = any(o.distance for o in obs)
    rows = []
    for o in sorted(obs, key=lambda o: (o.domain, o.source)):
        rows.append([o.source or o.domain, o.domain] + [o.factors.get(f, "") for f in factors]
                    + ["" if o.n_tasks is None else str(o.n_tasks),
                       "" if o.n_methods is None else str(o.n_methods),
                       "yes" if o.valid else "no"]
                    + [_pct(o.success.get(lv)) for lv in LEVELS]
                    + ([_num(o.distance.get(lv)) for lv in LEVELS] if with_distance else []))
    return _Table(["source", "domain", *factors, "tasks", "methods", "valid",
                   *[f"success {lv}" for lv in LEVELS],
                   *([f"distance {lv}" for lv in LEVELS] if with_distance else [])], rows)


def _num(v: float | None) -> str:
    return "–" if v is None else f"{v:.2f}"


def _pct(v: float | None) -> str:
    return "–" if v is None else f"{100 * v:.0f}%"


# ----------------------------------------------------------------------------------------------
# reading a run folder


def _evaluation_sections(ev: Evaluation, heading: str) -> list[_Section]:
    d = ev.domain
    info = (f"Domain `{d.name}` ({d.file or 'in memory'}): {d.n_tasks} tasks, {d.n_methods} "
            f"methods, {d.n_actions} actions; "
            + ("valid" if d.valid else f"**invalid** ({d.errors} error(s))")
            + f"; planner {ev.planner}, {ev.limits()} per problem, roots {ev.roots}.")
    paragraphs = [info]
    if d.unused_actions:
        paragraphs.append("Primitive actions used by no method: "
                          + ", ".join(f"`{a}`" for a in d.unused_actions) + ".")
    graded = ev.distance is not None
    sets = _Table(["problem set", "problems", "counted", "solved", "flawed", "success",
                   *(["mean distance", "distance unknown"] if graded else [])],
                  [[s.level, str(s.problems), str(s.counted), str(s.solved), str(s.flawed),
                    _pct(s.success_rate),
                    *([_num(s.mean_distance), str(s.distance_unknown)] if graded else [])]
                   for s in ev.sets])
    results = _Table(["level", "problem", "status", "time (s)", "plan length",
                      *(["distance"] if graded else []), "message"],
                     [[r.level, r.name, r.status.value, f"{r.time:.2f}",
                       "" if r.plan_length is None else str(r.plan_length),
                       *([_distance_cell(r)] if graded else []),
                       r.message[:160]] for r in ev.results])
    if graded:
        paragraphs.append(f"Distance: the fewest primitive actions that, inserted besides those the "
                          f"hierarchy produces, solve the problem (task insertion, up to {ev.distance}); "
                          "solved problems have distance 0.")
    worked = sorted({w for r in ev.results for w in r.problem_warnings})
    if worked:
        paragraphs.append("Flaws of the PDDL problems that were worked around (counted as "
                          "PANDA counts them; `--strict-problems` marks them flawed instead): "
                          + "; ".join(f"`{w}`" for w in worked) + ".")
    secs = [_Section(heading, 2, paragraphs, [sets, results])]
    diags = [x for x in d.diagnostics if x.severity in ("error", "warning")]
    if diags:
        secs.append(_Section("Validity diagnostics", 3, tables=[_Table(
            ["where", "code", "severity", "message"],
            [[f"{x.line}:{x.column}" if x.line else "", x.code, x.severity, x.message]
             for x in diags[:50]])]))
    return secs


def _distance_cell(r: ProblemResult) -> str:
    if r.distance is not None:
        shown = "; ".join(r.inserted[:3]) + (" …" if len(r.inserted) > 3 else "")
        return f"{r.distance}" + (f" ({shown})" if shown else "")
    return r.distance_note or "–"
def _dir_flaws(run: Path) -> _Section | None:
    """The files ``evaluate-dir`` skipped and the problem flaws it worked around."""
    rows: list[list[str]] = []
    try:
        meta = json.loads((run / "evaluate-dir.json").read_text(encoding="utf-8"))
        rows += [[f, "skipped", str(why)] for f, why in sorted(meta.get("skipped", {}).items())]
    except (OSError, ValueError, AttributeError):
        pass
    worked: set[str] = set()
    folder = run / "evaluations"
    for p in sorted(folder.glob("*.json")) if folder.is_dir() else []:
        try:
            worked.update(w for r in Evaluation.read(p).results for w in r.problem_warnings)
        except (OSError, ValueError):
            continue
    rows += [["", "problem flaw worked around", w] for w in sorted(worked)]
    if not rows:
        return None
    return _Section("Skipped files and problem flaws", 2,
                    ["Files whose names encode no factors are not evaluated; problems that use an "
                     "object they never declare are evaluated with it declared (as PANDA does) "
                     "unless `--strict-problems` is given."], [_Table(["file", "what", "why"], rows)])


def _failures(run: Path) -> _Table | None:
    rows = []
    for p in sorted((run / "cells").glob("*/error.json")) if (run / "cells").is_dir() else []:
        if (p.parent / "result.json").exists():
            continue
        try:
            data = json.loads(p.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue
        rows.append([str(data.get("cell", p.parent.name)), str(data.get("error", ""))[:300]])
    return _Table(["cell", "error"], rows) if rows else None


def _learning_section(folder: Path, notes: list[str]) -> _Section | None:
    """How the evaluated domain was learned, from a learning run folder (``vision2htn run``)."""
    path = folder / "run.json"
    if not path.is_file():
        return None
    from .learning import LearnResult

    try:
        r = LearnResult.load(folder)
    except (OSError, ValueError) as exc:
        notes.append(f"{path}: unreadable learning record ({exc})")
        return None
    rows = [
        ["learner", r.learner],
        ["model", r.model],
        ["status", r.status.value],
        ["attempts", str(len(r.attempts))],
        ["frames sent to the model", str(r.frames.count)],
        ["model requests", str(r.requests_sent)],
        ["tokens in / out", f"{r.usage.input_tokens or 0} / {r.usage.output_tokens or 0}"],
        ["cost", "$0 (no model calls)" if r.requests_sent == 0 and not r.usage.input_tokens
         else ("unknown" if r.cost_usd is None else f"${r.cost_usd:.4f}")],
        ["wall time", f"{r.wall_time_s:.1f} s"],
    ]
    paragraphs = [f"The domain was learned in `{folder}` (`domain.hddl`, `run.json`)."]
    if r.frames.sources:
        paragraphs.append("Demonstrations: " + ", ".join(f"`{d}`" for d in r.frames.sources) + ".")
    paragraphs.extend(r.input_notes)
    return _Section("Learning", 2, paragraphs, [_Table(["", "value"], rows)])


def _view_sections(run: Path, out: Path, notes: list[str]) -> list[_Section]:
    """Each learned domain's hierarchy, one plan tree per level and the repairs as diffs,
    written to ``out/views/``."""
    from .report_views import view_groups

    groups, more = view_groups(run)
    notes.extend(more)
    if not groups:
        return []
    folder = out / "views"
    folder.mkdir(parents=True, exist_ok=True)
    secs = [_Section("Learned domains", 2, [
        "Each learned domain's task hierarchy (root tasks with a heavy border; actions no "
        "method uses and tasks without a primitive refinement highlighted; recursion dashed), "
        "one solved plan's decomposition tree per problem level, and one diff per repair of "
        "the learning run. Hover a node for its declaration."])]
    for gi, g in enumerate(groups, 1):
        sec = _Section(g.title, 3, list(g.paragraphs))
        for vi, (title, svg) in enumerate(g.views, 1):
            path = folder / f"d{gi:02d}-{vi:02d}.svg"
            atomic_write_text(path, svg)
            sec.views.append(_View(title, path))
        secs.append(sec)
    return secs


def build_report(run_dir: str | Path, out_dir: str | Path | None = None,
                 ) -> tuple[str, list[_Section], list[str]]:
    """The title, sections and notes of the report of ``run_dir`` (figures written to
    ``out_dir/figures``)."""
    run = Path(run_dir)
    out = Path(out_dir) if out_dir is not None else run
    if not run.is_dir():
        raise ReportError(f"{run}: not a folder")
    notes: list[str] = []
    sections: list[_Section] = []
    title = f"Vision2HTN report: {run.name}"
    obs = load_observations(run)
    manifest_path = run / "manifest.json"
    summary: list[str] = []
    if manifest_path.is_file():
        try:
            m = Manifest.model_validate_json(manifest_path.read_text(encoding="utf-8"))
            title = f"Vision2HTN experiment: {m.name}"
            summary.append(f"{m.done} of {m.total} cells finished, {m.failed} failed; "
                           f"{m.input_tokens} input and {m.output_tokens} output tokens, "
                           f"estimated cost ${m.cost:.2f}.")
        except ValueError:
            notes.append(f"{manifest_path}: unreadable manifest")
    single = run / "evaluation.json"
    if not obs and single.is_file():
        ev = Evaluation.read(single)
        title = f"Vision2HTN evaluation: {ev.domain.name or run.name}"
        learned = _learning_section(run / "learn", notes)
        if learned is not None:
            title = f"Vision2HTN run: {ev.domain.name or run.name}"
            sections.append(learned)
        sections.extend(_evaluation_sections(ev, "Results"))
        sections.extend(_view_sections(run, out, notes))
        return title, sections, notes
    if not obs:
        raise ReportError(f"{run}: nothing to report (no cells/*/result.json, "
                          "observations.json or evaluation.json)")
    summary.append(f"{len(obs)} generated domain(s) over {len({o.domain for o in obs})} "
                   f"domain(s); {sum(o.valid for o in obs)} valid.")
    sections.append(_Section("Summary", 2, summary))
    metrics = list(METRICS)
    if any(o.distance for o in obs):
        metrics += list(DISTANCE_METRICS)
    a = analyze(obs, metrics=metrics)
    sections.append(_Section(
        "Numbers of tasks and methods and success rates by factor", 2,
        ["Mean ± sample sd per factor level; success rates are solved / counted problems "
         "(flawed problems are not counted)."],
        _descriptive_tables(a, metrics)))
    tests = _test_tables(a, metrics)
    sections.append(_Section("Mann–Whitney U tests", 2,
                             [] if tests else ["No factor has two levels to compare."], tests))
    if a.applicability:
        sections.append(_Section("Self-applicability and generality", 2,
                                 ["Domains learned without visual input have no own level and "
                                  "are not included."], [_applicability_table(a)]))
    try:
        figs = write_figures(obs, out / "figures")
        if figs:
            sections.append(_Section("Figures", 2, figures=figs))
    except FiguresUnavailable as exc:
        notes.append(str(exc))
        sections.append(_Section("Figures", 2, [f"No figures: {exc}."]))
    sections.append(_Section("All generated domains", 2, tables=[_observation_table(obs)]))
    flaws = _dir_flaws(run)
    if flaws is not None:
        sections.append(flaws)
    failures = _failures(run)
    if failures is not None:
        sections.append(_Section("Failed cells", 2, ["These cells did not finish; running the "
                                                     "experiment again retries them."],
                                 [failures]))
    invalid = [r for r in load_cell_results(run) if r.evaluation and not r.evaluation.valid]
    if invalid:
        sections.append(_Section("Invalid learned domains", 2, tables=[_Table(
            ["cell", "learner status", "attempts"],
            [[r.cell.id, r.learn.status.value, str(r.learn.attempts)] for r in invalid])]))
    sections.extend(_view_sections(run, out, notes))
    return title, sections, notes


def write_report(run_dir: str | Path, out_dir: str | Path | None = None) -> ReportFiles:
    """Write ``report.md``, ``report.html`` and ``figures/`` into ``out_dir`` (default:
    ``run_dir``)."""
    out = Path(out_dir) if out_dir is not None else Path(run_dir)
    title, sections, notes = build_report(run_dir, out)
    md_path = out / "report.md"
    html_path = out / "report.html"
    atomic_write_text(md_path, _render_md(title, sections, out))
    atomic_write_text(html_path, _render_html(title, sections))
    figs = [f for s in sections for f in s.figures]
    return ReportFiles(md_path, html_path, figs, notes)
