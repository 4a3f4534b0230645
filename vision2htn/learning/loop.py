""":func:`learn`: the loop over the stages — induction, then syntactic repairs until the domain is
valid, then semantic repairs until it is consistent.

>>> import inspect
>>> list(inspect.signature(learn).parameters)[:3]
['demos', 'domain', 'tasks']
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import hddl
from hddl import Domain, Report, TaskAnnotations

from ..cache import CacheError, CacheMode
from ..demos import DemosError, describe, discover_demos
from ..learners import LearnerNotAvailable, get_learner, is_learner_spec
from ..prompts import (
    Example,
    Prompt,
    induction_prompt,
    load_example,
    repair_prompt,
    semantic_repair_prompt,
    visual_kind,
)
from ..providers import ModelSpec, ProviderError, SpecError, Usage, parse_spec
from ..transport import Completion, Transport
from .checking import Checked, check_reply
from .external import BACKENDS, unknown_backends
from .extraction import reply_has_hddl
from .inputs import (
    load_frame_parts,
    read_check_problems,
    read_domain,
    read_tasks,
    read_traces,
    semantic_context,
)
from .options import LearnOptions
from .records import (
    Attempt,
    AttemptKind,
    AttemptStatus,
    CallInfo,
    FramesInfo,
    LearnError,
    LearnResult,
    LearnStatus,
    SemanticSummary,
    utc_now,
)
from .repair import quote_domain, quote_reply
from .run_folder import RunFolder, bound_reply
from .semantic import SemanticContext

__all__ = ["DEFAULT_EXAMPLE", "ProgressFn", "learn"]

#: the few-shot example used when one is asked for without a name (``example="default"``)
DEFAULT_EXAMPLE = "search_and_rescue"

ProgressFn = Callable[[str], None]

_FINAL = {
    AttemptStatus.CONSISTENT: LearnStatus.CONSISTENT,
    AttemptStatus.VALID: LearnStatus.VALID,
    AttemptStatus.INVALID: LearnStatus.INVALID,
}


def learn(
    demos: str | os.PathLike[str] | Sequence[str | os.PathLike[str]] | None,
    domain: str | os.PathLike[str] | Domain,
    *,
    tasks: str | os.PathLike[str] | TaskAnnotations | None = None,
    example: str | os.PathLike[str] | Example | None = None,
    check_problems: Sequence[str | os.PathLike[str]] | None = None,
    options: LearnOptions | None = None,
    out_dir: str | os.PathLike[str] | None = None,
    force: bool = False,
    transport: Transport | None = None,
    env: Mapping[str, str] | None = None,
    learner_options: Mapping[str, Any] | None = None,
    progress: ProgressFn | None = None,
    **settings: Any,
) -> LearnResult:
    """Learn an HDDL domain from demonstrations of a PDDL domain.

    ``demos``: video files and frame folders (``None`` or ``[]``: no visual input); a
    ``trace.json`` beside a video (or in a demo folder) is the demonstration's action sequence
    for the semantic stage.  ``domain``: a PDDL file, text or AST.  ``tasks``: annotated tasks
    (file, text or AST).  ``example``: a shipped few-shot example by name
    (``"search_and_rescue"``) or an HDDL file.  ``check_problems``: PDDL problem files (or
    folders) the learned domain must solve — the demonstrations' problems.

    Options come grouped in ``options`` (:class:`~vision2htn.learning.options.LearnOptions`)
    and/or by their flat names as keywords (``model="anthropic:claude-sonnet-4-5"``,
    ``max_repairs=3``, ``semantic=False``, ``cache_mode="replay"``; the keywords win).  The
    model is a provider spec (``openai:gpt-5.4``, ``anthropic:MODEL``, ``gemini:MODEL``,
    ``openai-responses:MODEL``, ``local:MODEL@URL``) or a learner name (``htn-maker``).

    ``out_dir``: the run folder (see :mod:`vision2htn.learning.run_folder`); a folder holding a
    finished run is refused unless ``force=True``, an unfinished one is resumed.

    Raises :class:`LearnError` for bad inputs or configuration (before any request); every
    outcome after that is a :class:`LearnStatus` of the result: ``consistent`` (valid and every
    semantic check passed), ``valid``, ``invalid``, ``no_hddl``, ``provider_error``,
    ``learner_error``.

    Example (with a server speaking the OpenAI wire format)::

        result = learn("demos/", "domain.pddl", tasks="tasks.pddl", model="openai:gpt-4o",
                       out_dir="runs/bw")
        print(result.status, result.domain_text)
    """
    try:
        opts = LearnOptions.from_flat(settings, base=options)
    except ValueError as exc:
        raise LearnError(str(exc)) from None
    return _Run(opts, progress).go(demos, domain, tasks, example, check_problems, out_dir, force,
                                   transport, env, learner_options)


class _Run:
    """One run's state: the record, the folder, the transport; each method is one step."""

    def __init__(self, opts: LearnOptions, progress: ProgressFn | None) -> None:
        self.opts = opts
        self.say: ProgressFn = progress or (lambda _msg: None)
        self.progress = progress
        self.t_start = time.perf_counter()
        self.started = utc_now()
        self.seen: dict[str, int] = {}
        self.folder: RunFolder | None = None
        self.sent_before = 0
        self.transport: Transport
        self.result: LearnResult

    # -- the whole run -------------------------------------------------------------------------
    def go(self, demos: Any, domain: Any, tasks: Any, example: Any, check_problems: Any,
           out_dir: Any, force: bool, transport: Transport | None, env: Mapping[str, str] | None,
           learner_options: Mapping[str, Any] | None) -> LearnResult:
        o = self.opts
        try:  # videos, frame folders, demo folders, folders of them: one discovery for all callers
            found_demos = discover_demos(demos, frames=not is_learner_spec(o.model.model))
        except DemosError as exc:
            raise LearnError(str(exc)) from exc
        demo_list: list[str | os.PathLike[str]] = [d.source for d in found_demos]
        self.found_demos = found_demos
        bad = unknown_backends(o.validation.backends)
        if bad:
            raise LearnError(f"unknown validation backend {bad[0]!r}: use native, {', '.join(sorted(BACKENDS))}")
        learner_name, spec, repair_spec = self._who(o.model.model, o.model.repair_model)
        own = transport is None
        if transport is None:
            cache = o.cache.cache
            transport = Transport(cache=cache, cache_mode=o.cache.cache_mode, retry=o.model.retry, env=env)
        try:  # a transport passed in keeps what is not set here
            transport.configure(timeout=o.model.timeout, run_timeout=o.model.run_timeout,
                                max_reply_bytes=o.model.max_reply_bytes)
        except ValueError as exc:
            raise LearnError(str(exc)) from exc
        self.transport = transport
        self.sent_before = transport.requests_sent
        saved_on_event = transport.on_event
        if self.progress is not None and saved_on_event is None:
            transport.on_event = lambda msg: self.say(f"    {msg}")
        try:
            self._preflight(spec, repair_spec)
            pddl, pddl_text, _label = read_domain(domain)
            tasks_node, tasks_text, task_problems = read_tasks(tasks)
            for p in task_problems:
                self.say(f"tasks: {p}")
            if learner_name is not None:
                learner = get_learner(learner_name)
                if hasattr(learner, "check_inputs"):  # e.g. htn-maker: tasks, demonstrations
                    problem = learner.check_inputs(demo_list, tasks_node)
                    if problem:
                        raise LearnError(problem)
            try:
                ex = load_example(example) if isinstance(example, (str, os.PathLike)) else example
            except FileNotFoundError as exc:
                raise LearnError(str(exc)) from exc
            problems, problem_notes = read_check_problems(check_problems, pddl)
            traces, trace_notes = read_traces(demo_list, pddl)
            trace_notes = problem_notes + trace_notes
            for note in trace_notes:
                self.say(note)
            # the frames are an input too: unreadable demonstrations are a LearnError before the
            # run folder is touched
            frames, frames_info = ([], FramesInfo()) if learner_name is not None else load_frame_parts(
                demo_list, fps=o.frames.fps, keyframes=o.frames.keyframes, max_side=o.frames.max_side,
                max_frames=o.frames.max_frames, jpeg_quality=o.frames.jpeg_quality)
            if out_dir is not None:
                self.folder = RunFolder.claim(out_dir, force=force)
                if self.folder.resumed:
                    self.say(f"resuming the unfinished run in {out_dir}")
            self.result = LearnResult(
                status=LearnStatus.RUNNING,
                learner=learner_name or "model",
                model=str(spec) if spec else (learner_name or o.model.model),
                repair_model=str(repair_spec) if repair_spec is not None else None,
                domain_name=pddl.name,
                started_at=self.started,
                out_dir=str(out_dir) if out_dir is not None else None,
                version=_version(),
                settings={**o.flat(), "tasks": _label_of(tasks, tasks_node), "example": ex.name if ex else None,
                          "check_problems": [n for n, _ in problems], "traces": [t.name for t in traces]},
                input_notes=[f"tasks: {p}" for p in task_problems] + trace_notes,
            )
            # the record exists from the start, before the first (possibly long) call
            self._save()
            semantic_on = o.semantic.semantic
            if semantic_on is None:
                semantic_on = learner_name is None and bool(traces or problems)
            ctx = (semantic_context(traces, problems, tasks_node, budget=o.semantic.semantic_budget,
                                    max_nodes=o.semantic.semantic_max_nodes,
                                    max_insertions=o.semantic.max_insertions, roots=o.semantic.roots)
                   if semantic_on else None)
            if semantic_on and ctx is not None and not ctx.empty:
                self.say(f"semantic checks: {len(traces)} trace(s), {len(problems)} problem(s)")
            if learner_name is not None:
                return self._learner_run(learner_name, demo_list, pddl, pddl_text, tasks_node, ctx,
                                         repair_spec, learner_options)
            assert spec is not None
            self.result.frames = frames_info
            self._save()
            self.say(f"frames: {describe(found_demos, frames=len(frames))} in "
                     f"{self.result.frames.load_time_s:.2f} s")
            prompt = induction_prompt(
                pddl_text, domain_name=pddl.name, frames=frames,
                visual_kind=visual_kind(demo_list) if demo_list else "videos",
                demo_count=len(demo_list), tasks=tasks_text, example=ex)
            last = self._call(1, "induction", spec, prompt, pddl, ctx)
            if last is None:
                return self._finish(None, LearnStatus.PROVIDER_ERROR)
            return self._repairs(last, pddl, pddl_text, repair_spec, ctx, o.repair.max_repairs)
        finally:
            transport.on_event = saved_on_event
            if own:
                transport.close()

    # -- steps -----------------------------------------------------------------------------------
    def _who(self, model: str, repair_model: str | None) -> tuple[str | None, ModelSpec | None, ModelSpec | None]:
        try:
            if is_learner_spec(model):
                name = model.strip().lower()
                get_learner(name)
                return name, None, parse_spec(repair_model) if repair_model else None
            spec = parse_spec(model)
            return None, spec, parse_spec(repair_model) if repair_model else spec
        except (SpecError, LearnerNotAvailable) as exc:
            raise LearnError(str(exc)) from exc

    def _preflight(self, spec: ModelSpec | None, repair_spec: ModelSpec | None) -> None:
        t = self.transport
        if spec is None and repair_spec is None:
            return
        try:
            if t.cache is not None:
                t.cache.check()
        except CacheError as exc:
            raise LearnError(str(exc)) from exc
        if self.opts.cache.cache_mode is not CacheMode.REPLAY and t.cache_mode is not CacheMode.REPLAY:
            for s in dict.fromkeys(x for x in (spec, repair_spec) if x is not None):
                try:
                    t.check_key(s)
                except ProviderError as exc:
                    raise LearnError(exc.message) from exc

    def _learner_run(self, name: str, demos: list[Any], pddl: Domain, pddl_text: str,
                     tasks: TaskAnnotations | None, ctx: SemanticContext | None,
                     repair_spec: ModelSpec | None, learner_options: Mapping[str, Any] | None) -> LearnResult:
        learner = get_learner(name)
        self.result.frames = FramesInfo(sources=[str(d) for d in demos])
        self.say(f"[1] {name}: learning from {describe(self.found_demos)}")
        a0, started = time.perf_counter(), utc_now()
        try:
            learned = learner.learn([Path(d) for d in demos], pddl, tasks, **dict(learner_options or {}))
        except Exception as exc:  # a learner's failure is an outcome, not a crash
            att = Attempt(index=1, kind="learner", model=name, status=AttemptStatus.LEARNER_ERROR,
                          error=f"{type(exc).__name__}: {exc}", wall_time_s=time.perf_counter() - a0,
                          started_at=started)
            self._record(att, None, None, None)
            self.say(f"[1] {name} failed: {exc}")
            return self._finish(None, LearnStatus.LEARNER_ERROR)
        text = hddl.dumps(learned, comments=True)
        last = check_reply(text, pddl, backends=self.opts.validation.backends, strict=self.opts.validation.strict,
                           semantic=ctx)
        att = _attempt(1, "learner", name, None, text, None, last, time.perf_counter() - a0, started)
        self._record(att, None, last, text)
        self.say(_summary(att))
        # a learner's output is repaired only when a repair model is given
        if repair_spec is None:
            return self._finish(last, _FINAL.get(last.status, LearnStatus.INVALID))
        return self._repairs(last, pddl, pddl_text, repair_spec, ctx, self.opts.repair.max_repairs)

    def _repairs(self, last: Checked, pddl: Domain, pddl_text: str, repair_spec: ModelSpec | None,
                 ctx: SemanticContext | None, max_repairs: int) -> LearnResult:
        best = _best(None, last)
        n = len(self.result.attempts)
        syntax_left, semantic_left = max_repairs, self.opts.repair.max_semantic_repairs
        while repair_spec is not None:
            if last.status in (AttemptStatus.VALID, AttemptStatus.CONSISTENT):
                # only findings go back to the model: an undecided check (a time limit) is no
                # reason to change a domain
                if (last.status is AttemptStatus.CONSISTENT or last.semantic is None
                        or last.semantic.failed == 0 or semantic_left <= 0):
                    break
                semantic_left -= 1
                kind: AttemptKind = "semantic-repair"
                prompt = semantic_repair_prompt(domain_name=pddl.name, pddl_domain=pddl_text,
                                                domain_text=last.text, findings=last.semantic_problems())
            else:
                if syntax_left <= 0:
                    break
                syntax_left -= 1
                kind = "repair"
                prompt = self._syntax_repair_prompt(last, pddl, pddl_text)
            if self._deadline_passed(n + 1):
                break
            n += 1
            checked = self._call(n, kind, repair_spec, prompt, pddl, ctx)
            if checked is None:
                return self._finish(best, LearnStatus.PROVIDER_ERROR)
            last = checked
            best = _best(best, last)
        return self._finish(best, self._status(best, last))

    def _status(self, best: Checked | None, last: Checked) -> LearnStatus:
        if best is not None and best.status in (AttemptStatus.VALID, AttemptStatus.CONSISTENT):
            return _FINAL[best.status]
        if last.status is AttemptStatus.NO_HDDL:
            return LearnStatus.NO_HDDL if best is None else LearnStatus.INVALID
        return _FINAL.get(last.status, LearnStatus.INVALID)

    def _syntax_repair_prompt(self, last: Checked, pddl: Domain, pddl_text: str) -> Prompt:
        prev = self.result.attempts[-1]
        if last.status is AttemptStatus.NO_HDDL:
            # never resend a huge reply of prose: its beginning and end say what went wrong
            return repair_prompt(domain_name=pddl.name, pddl_domain=pddl_text,
                                 domain_text=quote_reply(last.text), errors=_no_hddl_text(last.report),
                                 no_hddl=True, truncated=prev.truncated)
        quoted, _whole = quote_domain(last.text, last.report.diagnostics)
        return repair_prompt(domain_name=pddl.name, pddl_domain=pddl_text, domain_text=quoted,
                             errors=last.problems(), truncated=prev.truncated)

    def _deadline_passed(self, index: int) -> bool:
        limit = self.opts.model.run_timeout
        if limit is None or time.perf_counter() - self.t_start < limit:
            return False
        self.result.stopped = f"the run deadline of {limit:g} s was reached before attempt {index}"
        self.say(self.result.stopped)
        return True

    def _call(self, index: int, kind: AttemptKind, spec: ModelSpec, prompt: Prompt, pddl: Domain,
              ctx: SemanticContext | None) -> Checked | None:
        """One call and its check; None after a provider error (recorded)."""
        m = self.opts.model
        a0, started = time.perf_counter(), utc_now()
        request = prompt.to_request(max_output_tokens=m.max_output_tokens, temperature=m.temperature, seed=m.seed)
        # a repair prompt identical to an earlier one of this run (the model repeated itself) must
        # get a fresh sample, not the cached reply; counting keeps reruns deterministic
        base = self.transport.key_for(spec, request)
        variant = self.seen.get(base, 0)
        self.seen[base] = variant + 1
        images = f", {len(prompt.frames)} images" if prompt.frames else ""
        again = f" (repeat {variant})" if variant else ""
        self.say(f"[{index}] {kind}: asking {spec}{images}{again}")
        try:
            completion = self.transport.complete(spec, request, variant=variant, usable=reply_has_hddl)
        except ProviderError as exc:
            key = self.transport.key_for(spec, request, variant)
            wall = time.perf_counter() - a0
            call = CallInfo.of_error(str(spec), key, exc, wall)
            att = Attempt(index=index, kind=kind, model=str(spec), status=AttemptStatus.PROVIDER_ERROR,
                          prompt_digest=key, images=len(prompt.frames), error=str(exc), call=call,
                          wall_time_s=wall, model_time_s=sum(r.elapsed_s + r.waited_s for r in call.http),
                          started_at=started)
            self._record(att, prompt, None, None)
            self.say(f"[{index}] {kind}: {exc}")
            return None
        checked = check_reply(completion.text, pddl, backends=self.opts.validation.backends,
                              strict=self.opts.validation.strict, semantic=ctx)
        att = _attempt(index, kind, str(spec), prompt, completion.text, completion, checked,
                       time.perf_counter() - a0, started)
        self._record(att, prompt, checked, completion.text)
        self.say(_summary(att))
        return checked

    def _record(self, att: Attempt, prompt: Prompt | None, checked: Checked | None, reply: str | None) -> None:
        self.result.attempts.append(att)
        if checked is not None and checked.semantic is not None:
            self.result.semantic_time_s += checked.semantic.time_s
        if self.folder is not None:
            att.files = self.folder.write_attempt(att, prompt, checked, reply)
        self._save()

    def _save(self, final: bool = False) -> None:
        self.result.requests_sent = self.transport.requests_sent - self.sent_before
        if self.folder is not None:
            self.folder.save(self.result, final=final)

    def _finish(self, best: Checked | None, status: LearnStatus) -> LearnResult:
        r = self.result
        r.status = status
        if best is not None and best.domain is not None:
            r.domain = best.domain
            r.domain_text = best.text
        usage = Usage()
        cost: float | None = 0.0
        for a in r.attempts:
            if a.call is None or a.call.error is not None:
                continue
            usage = usage + a.call.usage
            cost = None if cost is None or a.call.cost_usd is None else cost + a.call.cost_usd
        r.usage = usage
        r.cost_usd = cost if any(a.call and a.call.error is None for a in r.attempts) else None
        r.wall_time_s = time.perf_counter() - self.t_start
        self._save(final=True)
        return r


def _label_of(tasks: Any, node: TaskAnnotations | None) -> str | None:
    if isinstance(tasks, (str, os.PathLike)) and "\n" not in str(tasks) and "(" not in str(tasks):
        return str(tasks)
    return node.name if node else None


def _no_hddl_text(report: Report) -> str:
    return " ".join(d.message.rstrip(".") + "." for d in report.errors) if report.errors else ""


def _rank(c: Checked) -> int:
    return {AttemptStatus.CONSISTENT: 3, AttemptStatus.VALID: 2}.get(c.status, 1 if c.domain is not None else 0)


def _best(best: Checked | None, last: Checked | None) -> Checked | None:
    """The domain to keep: the best status so far (consistent > valid > parsed), the latest
    among equals — so a semantic repair that breaks the syntax never replaces a valid domain."""
    if last is None or last.domain is None:
        return best
    if best is None or _rank(last) >= _rank(best):
        return last
    return best


def _attempt(index: int, kind: AttemptKind, model: str, prompt: Prompt | None, reply: str | None,
             completion: Completion | None, checked: Checked, wall: float, started: str) -> Attempt:
    model_time = sum(r.elapsed_s + r.waited_s for r in completion.http) if completion else 0.0
    diags = [d.to_dict() for d in checked.report.diagnostics]
    sem = None
    if checked.semantic is not None:
        s = checked.semantic
        diags += [d.to_dict() for d in s.report.diagnostics]
        sem = SemanticSummary(consistent=s.consistent, checks=len(s.outcomes), failed=s.failed,
                              undecided=s.undecided,
                              lines=[o.line for o in s.outcomes], time_s=s.time_s)
    return Attempt(
        index=index, kind=kind, model=model, status=checked.status,
        prompt_digest=completion.request_key if completion else None,
        images=len(prompt.frames) if prompt else 0,
        reply=bound_reply(reply) if reply is not None else None,
        truncated=bool(completion and completion.truncated),
        call=CallInfo.of(completion) if completion else None,
        merge=checked.merged.kind if checked.merged else None,
        merge_notes=checked.merged.notes if checked.merged else [],
        diagnostics=diags, errors=len(checked.report.errors), warnings=len(checked.report.warnings),
        wall_time_s=wall, model_time_s=model_time, started_at=started,
        stages=dict(checked.stages), semantic=sem,
    )


def _summary(att: Attempt) -> str:
    bits = [f"[{att.index}] {att.kind}: {att.status.value}"]
    if att.call is not None:
        c = att.call
        bits.append("cached" if c.cached else f"{att.model_time_s:.1f} s")
        if c.usage.total_tokens is not None:
            bits.append(f"{c.usage.input_tokens or 0}+{c.usage.output_tokens or 0} tokens")
        if c.truncated:
            bits.append("TRUNCATED")
    if att.errors or att.warnings:
        bits.append(f"{att.errors} error(s), {att.warnings} warning(s)")
    if att.semantic is not None:
        sem = att.semantic
        passed = sem.checks - sem.failed - sem.undecided
        bits.append(f"semantic {passed}/{sem.checks} passed" + (f", {sem.undecided} undecided" if sem.undecided else "")
                    + f" in {sem.time_s:.1f} s")
    changed = [n for n in att.merge_notes if n.kind.startswith("action")]
    if changed:
        bits.append("actions: " + ", ".join(f"{n.name} {n.kind.split('-')[1]}" for n in changed))
    return ", ".join(bits)


def _version() -> str:
    from .. import __version__

    return __version__
