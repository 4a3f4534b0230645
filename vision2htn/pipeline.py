"""The whole pipeline on one example folder: demonstrations → learning → evaluation → report.

This is the project's main job (``vision2htn run examples/blocksworld``).  With the default
learner, ``htn-maker``, it needs no model and no network: the demonstrations' frames are
perceived into traces (from the pixels, for Blocksworld and Overcooked; the perceived traces are
checked against the renderer's ``trace.json`` and any disagreement is reported), HTN-Maker learns methods for the example's annotated tasks, the learned domain is validated and
evaluated on every problem set of the example, and a Markdown and HTML report is written.

An example folder holds ``domain.pddl``, ``tasks.pddl``, ``problems/{basic,intermediate,hard}/``
and ``demos/<level>/<problem>/demo.mp4`` (rendered on the fly when missing).

>>> from vision2htn.pipeline import run_example
>>> result = run_example("examples/blocksworld", "runs/blocksworld")  # doctest: +SKIP
>>> result.evaluation.success_rate("hard")  # doctest: +SKIP
1.0
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from .demos import DemosError, demo_name, describe, discover_demos
from .evaluation import Evaluation, atomic_write_text, evaluate
from .learning import LearnResult, learn
from .report import ReportFiles, write_report

__all__ = ["PipelineError", "PipelineResult", "run_example"]

LEVELS = ("basic", "intermediate", "hard")


class PipelineError(ValueError):
    """The folder is not an example, or a stage could not run; the message says which."""


@dataclass
class PipelineResult:
    """What :func:`run_example` produced, and where it wrote it."""

    out_dir: Path
    demos: list[Path]
    learn: LearnResult
    evaluation: Evaluation | None
    report: ReportFiles | None
    seconds: dict[str, float] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.learn.valid and self.evaluation is not None


def _videos(folder: Path) -> list[Path]:
    """The demonstration videos in a level folder (the discovery ``learn()`` uses)."""
    if not folder.is_dir():
        return []
    try:
        return [d.source for d in discover_demos(folder) if d.kind == "video"]
    except DemosError:
        return []


def _demos(example: Path, out: Path, levels: Sequence[str], say: Callable[[str], None]) -> list[Path]:
    """The demonstration videos of the given levels; rendered into ``out/demos`` if the example
    ships none (a fresh clone ships them; a user's own example may not)."""
    found: list[Path] = []
    missing = []
    for level in levels:
        vids = _videos(example / "demos" / level)
        if vids:
            found.extend(vids)
        else:
            missing.append(level)
    if missing:
        from .render.demos import make_demos

        say(f"rendering demonstrations for {', '.join(missing)} ...")
        target = out / "demos"
        make_demos(example, out=target, counts={lv: (None if lv in missing else 0) for lv in LEVELS})
        for level in missing:
            found.extend(_videos(target / level))
    if not found:
        raise PipelineError(f"{example}: no demonstrations for level(s) {', '.join(levels)}")
    return found


def _preflight(model: str) -> None:
    from .learners import is_learner_spec
    from .providers import ProviderError, SpecError, checked_base_url, parse_spec, resolve_key

    if is_learner_spec(model):
        return
    try:
        spec = parse_spec(model)
        resolve_key(spec)
        checked_base_url(spec)
    except SpecError as exc:
        raise PipelineError(str(exc)) from None
    except ProviderError as exc:
        raise PipelineError(exc.message) from None


def _check_perception(example: Path, demos: Sequence[Path], say: Callable[[str], None]) -> list[dict[str, object]]:
    """Perceive the demonstrations and compare them with their ``trace.json`` (reported, never
    raised: the learner then uses the same perceptions)."""
    import hddl

    from .perceive import CheckStatus, check_demos

    try:
        domain = hddl.parse_domain(example / "domain.pddl")
    except hddl.ParseError:
        return []  # the learner reports the domain's errors
    checks = check_demos(demos, domain)
    perceived = [c for c in checks if c.status is not CheckStatus.NOT_PERCEIVED]
    if perceived:
        agree = sum(c.status in (CheckStatus.AGREES, CheckStatus.AGREES_UNSURE) for c in perceived)
        say(f"perception: {agree} of {len(perceived)} demonstration(s) perceived as in their trace.json")
    for c in checks:
        if c.status in (CheckStatus.DISAGREES, CheckStatus.FAILED):
            say(f"  perception {c.status.value}: {c.demo}: {c.message}")
    return [c.to_json() for c in checks]


def run_example(
    example: str | os.PathLike[str],
    out_dir: str | os.PathLike[str],
    *,
    model: str = "htn-maker",
    levels: Sequence[str] = ("basic",),
    timeout: float | None = 60,
    jobs: int | None = None,
    max_nodes: int | None = None,
    cache: str | os.PathLike[str] | None = None,
    request_timeout: float | None = None,
    run_timeout: float | None = None,
    progress: Callable[[str], None] | None = None,
    check_problems: Sequence[str | os.PathLike[str]] | None = None,
    semantic: bool | None = None,
) -> PipelineResult:
    """Run demonstrations → frames → traces → learner → validation → evaluation → report.

    ``levels``: which demonstrations to learn from (the study's visual-input levels).
    ``model``: ``htn-maker`` (offline) or any provider spec of :func:`vision2htn.learn`.
    ``request_timeout`` / ``run_timeout``: the model requests' deadlines (see :func:`vision2htn.learn`).
    ``timeout`` and ``max_nodes``: the planner's limits per problem in the evaluation (see
    :func:`vision2htn.evaluate`; ``timeout=None`` with ``max_nodes``: no deadline).
    Writes ``out_dir/learn/`` (the learning run folder), ``out_dir/evaluation.json`` and
    ``evaluation.jsonl``, ``out_dir/report.md`` and ``report.html``, and ``out_dir/pipeline.json``.
    ``check_problems``: the demonstration problems of the semantic stage (default: the example's
    problems of the demonstrated levels); ``semantic``: on/off (default: on for model learners).
    The learning folder ``out_dir/learn/`` belongs to the pipeline and is replaced on a rerun.
    """
    say = progress or (lambda _msg: None)
    ex = Path(example)
    out = Path(out_dir)
    for name in ("domain.pddl", "problems"):
        if not (ex / name).exists():
            raise PipelineError(f"{ex} is not an example folder: {name} is missing")
    bad = [lv for lv in levels if lv not in LEVELS]
    if bad:
        raise PipelineError(f"unknown level(s) {', '.join(bad)}: use {', '.join(LEVELS)}")
    _preflight(model)  # a missing key or a bad spec: said before any folder is made
    out.mkdir(parents=True, exist_ok=True)
    tasks = ex / "tasks.pddl"
    seconds: dict[str, float] = {}

    t0 = time.perf_counter()
    demos = _demos(ex, out, levels, say)
    seconds["demos"] = time.perf_counter() - t0
    say(f"{describe(discover_demos(demos))}: {', '.join(demo_name(p) for p in demos)}")

    perception: list[dict[str, object]] = []
    if model == "htn-maker":
        t0 = time.perf_counter()
        perception = _check_perception(ex, demos, say)
        seconds["perceive"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    say(f"learning with {model} ...")
    if check_problems is None:
        check_problems = [ex / "problems" / lv for lv in levels if (ex / "problems" / lv).is_dir()]
    learned = learn(
        [str(p) for p in demos],
        ex / "domain.pddl",
        tasks=tasks if tasks.is_file() else None,
        check_problems=check_problems,
        model=model,
        out_dir=out / "learn",
        force=True,
        cache=cache,
        semantic=semantic,
        timeout=request_timeout,
        run_timeout=run_timeout,
    )
    seconds["learn"] = time.perf_counter() - t0
    say(f"learned: {learned.message}")

    evaluation: Evaluation | None = None
    report: ReportFiles | None = None
    domain_file = out / "learn" / "domain.hddl"
    if learned.valid and domain_file.is_file():
        t0 = time.perf_counter()
        say("evaluating on the example's problem sets ...")
        evaluation = evaluate(
            domain_file,
            ex / "problems",
            tasks=tasks if tasks.is_file() else None,
            timeout=timeout,
            max_nodes=max_nodes,
            jobs=jobs,
            out=out / "evaluation.jsonl",
            pddl_domain=ex / "domain.pddl",
        )
        atomic_write_text(out / "evaluation.json", evaluation.model_dump_json(indent=1) + "\n")
        seconds["evaluate"] = time.perf_counter() - t0
        for level in LEVELS:
            rate = evaluation.success_rate(level)
            if rate is not None:
                say(f"  {level}: {rate:.0%} solved")
        t0 = time.perf_counter()
        report = write_report(out)
        seconds["report"] = time.perf_counter() - t0
        say(f"report: {report.markdown} and {report.html}")
    record = {
        "example": str(ex),
        "model": model,
        "levels": list(levels),
        "demos": [str(p) for p in demos],
        "learn_status": learned.status.value,
        "valid": learned.valid,
        "success": (
            {lv: evaluation.success_rate(lv) for lv in LEVELS} if evaluation is not None else None
        ),
        "seconds": seconds,
        "perception": perception,
    }
    atomic_write_text(out / "pipeline.json", json.dumps(record, indent=1, sort_keys=True) + "\n")
    return PipelineResult(out, demos, learned, evaluation, report, seconds)
