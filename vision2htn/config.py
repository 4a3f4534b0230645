"""Experiment configuration: pydantic models read from TOML, and the factor vocabulary.

The factors follow the study (and the file names of its generated domains,
``<domain>_<visual>_<model>_<withTask|noTask>_<withExample|noExample>.hddl``):

- ``tasks``: pre-defined compound tasks given (``withTask``) or not (``noTask``);
- ``visual``: the visual input, ``null`` (none), ``basic``, ``intermediate`` or ``hard``;
- ``model``: the model (a label such as ``openai``; in experiments the label of a model spec);
- ``example``: a few-shot example given (``withExample``) or not (``noExample``).

A minimal configuration (paths are relative to the TOML file):

.. code-block:: toml

    name = "study"
    repetitions = 3

    [factors]
    tasks = [true, false]
    visual = ["none", "basic", "intermediate", "hard"]
    models = ["openai:gpt-5.4", { spec = "anthropic:claude-opus-4", label = "claude" }]
    shots = ["one-shot", "few-shot"]

    [[domains]]
    name = "blocksworld"
    domain = "blocksworld/domain.pddl"
    tasks = "blocksworld/tasks.pddl"
    problems = "blocksworld/pddl_problems"      # a folder with basic/ intermediate/ hard/
    demos = { basic = "demos/basic", intermediate = "demos/intermediate", hard = "demos/hard" }

>>> cfg = ExperimentConfig.model_validate({
...     "domains": [{"name": "bw", "domain": "d.pddl", "problems": "p"}],
...     "factors": {"models": ["htn-maker"], "visual": ["none"]}})
>>> [c.id for c in cfg.cells()]
['bw_null_htn-maker_withTask_noExample_r1', 'bw_null_htn-maker_withTask_withExample_r1', 'bw_null_htn-maker_noTask_noExample_r1', 'bw_null_htn-maker_noTask_withExample_r1']
"""

from __future__ import annotations

import hashlib
import json
import re
import sys
from pathlib import Path
from typing import Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    PrivateAttr,
    SerializerFunctionWrapHandler,
    ValidationError,
    field_validator,
    model_serializer,
    model_validator,
)

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib  # type: ignore[import-not-found,no-redef,unused-ignore]

__all__ = [
    "EXAMPLE_LEVELS",
    "FACTORS",
    "LEVELS",
    "TASK_LEVELS",
    "VISUAL_LEVELS",
    "Cell",
    "Concurrency",
    "ConfigError",
    "DomainSpec",
    "EvaluationSettings",
    "ExperimentConfig",
    "Factors",
    "LearnSettings",
    "ModelSpec",
    "load_config",
    "model_label",
    "normalize_example",
    "normalize_tasks",
    "normalize_visual",
    "toml_key_lines",
]

#: the problem-set levels, in the study's order
LEVELS: tuple[str, ...] = ("basic", "intermediate", "hard")
#: visual-input levels; ``null`` is "no visual input"
VISUAL_LEVELS: tuple[str, ...] = ("null", *LEVELS)
TASK_LEVELS: tuple[str, ...] = ("withTask", "noTask")
EXAMPLE_LEVELS: tuple[str, ...] = ("noExample", "withExample")
#: the factors of the grid, in display order
FACTORS: tuple[str, ...] = ("tasks", "visual", "model", "example")


class ConfigError(ValueError):
    """A configuration that cannot be read or is invalid; the message names the file and field."""


_VISUAL_ALIASES = {"null": "null", "none": "null", "no": "null", "basic": "basic",
                   "intermediate": "intermediate", "hard": "hard"}
_TASK_ALIASES = {"withtask": "withTask", "with": "withTask", "true": "withTask", "yes": "withTask",
                 "notask": "noTask", "without": "noTask", "false": "noTask", "no": "noTask"}
_EXAMPLE_ALIASES = {"withexample": "withExample", "few-shot": "withExample",
                    "fewshot": "withExample", "true": "withExample", "yes": "withExample",
                    "noexample": "noExample", "one-shot": "noExample", "oneshot": "noExample",
                    "zero-shot": "noExample", "false": "noExample", "no": "noExample"}


def _alias(value: object, table: dict[str, str], what: str) -> str:
    text = str(value).strip().casefold() if not isinstance(value, bool) else str(value).casefold()
    if text in table:
        return table[text]
    raise ValueError(f"unknown {what} level {value!r} (expected one of {sorted(set(table.values()))})")


def normalize_visual(value: object) -> str:
    """``"none"``/``"null"`` → ``"null"``; ``"basic"``, ``"intermediate"``, ``"hard"`` as is.

    >>> normalize_visual("None")
    'null'
    """
    return _alias(value, _VISUAL_ALIASES, "visual")


def normalize_tasks(value: object) -> str:
    """``True``/``"withTask"`` → ``"withTask"``; ``False``/``"noTask"`` → ``"noTask"``.

    >>> normalize_tasks(False)
    'noTask'
    """
    return _alias(value, _TASK_ALIASES, "tasks")


def normalize_example(value: object) -> str:
    """``"few-shot"``/``True``/``"withExample"`` → ``"withExample"``; ``"one-shot"``,
    ``"zero-shot"``, ``False``, ``"noExample"`` → ``"noExample"``.

    The study's "one-shot" prompt carries no worked example; "few-shot" adds one.

    >>> normalize_example("few-shot")
    'withExample'
    """
    return _alias(value, _EXAMPLE_ALIASES, "example")


def model_label(spec: str) -> str:
    """A file-name-safe label for a model spec: the provider for well-known APIs, otherwise the
    spec with every character outside ``[A-Za-z0-9.-]`` replaced by ``-`` (never ``_``, which
    separates the factors in file names).

    >>> model_label("openai:gpt-5.4"), model_label("local:qwen@http://h:1/v1")
    ('openai-gpt-5.4', 'local-qwen-http-h-1-v1')
    """
    from .providers import redact_url

    slug = re.sub(r"[^A-Za-z0-9.\-]+", "-", redact_url(spec)).strip("-")
    return slug or "model"


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


def _check_model_spec(spec: str) -> None:
    """A ``ValueError`` for a spec that ``learn()`` would refuse (unknown provider or learner,
    a malformed base URL)."""
    from .learners import is_learner_spec
    from .providers import SpecError, is_provider_spec, parse_spec

    if is_learner_spec(spec):
        return
    if not is_provider_spec(spec):
        return  # not a spec the default learner runs: check_inputs() says so
    try:
        parse_spec(spec)
    except SpecError as exc:
        raise ValueError(str(exc)) from None


class ModelSpec(_Model):
    """A model: the spec given to ``learn`` and the label used in cell ids and tables."""

    spec: str
    label: str = ""

    @field_validator("spec")
    @classmethod
    def _spec(cls, v: str) -> str:
        _check_model_spec(v)
        return v

    @model_validator(mode="after")
    def _label(self) -> ModelSpec:
        if not self.label:
            object.__setattr__(self, "label", model_label(self.spec))
        elif "_" in self.label or "/" in self.label:
            raise ValueError(f"model label {self.label!r} must not contain '_' or '/'")
        return self


class Factors(_Model):
    """The levels of each factor (every combination is one cell per repetition)."""

    tasks: list[str] = Field(default_factory=lambda: list(TASK_LEVELS))
    visual: list[str] = Field(default_factory=lambda: list(VISUAL_LEVELS))
    models: list[ModelSpec]
    #: also accepted as ``shots = ["one-shot", "few-shot"]``
    example: list[str] = Field(default_factory=lambda: list(EXAMPLE_LEVELS))

    @model_validator(mode="before")
    @classmethod
    def _shots(cls, data: Any) -> Any:
        if isinstance(data, dict) and "shots" in data:
            data = dict(data)
            if "example" in data:
                raise ValueError("give either 'shots' or 'example', not both")
            data["example"] = data.pop("shots")
        return data

    @field_validator("tasks", mode="before")
    @classmethod
    def _tasks(cls, v: Any) -> list[str]:
        return _unique([normalize_tasks(x) for x in _as_list(v)], "tasks")

    @field_validator("visual", mode="before")
    @classmethod
    def _visual(cls, v: Any) -> list[str]:
        return _unique([normalize_visual(x) for x in _as_list(v)], "visual")

    @field_validator("example", mode="before")
    @classmethod
    def _example(cls, v: Any) -> list[str]:
        return _unique([normalize_example(x) for x in _as_list(v)], "example")

    @field_validator("models", mode="before")
    @classmethod
    def _models(cls, v: Any) -> list[Any]:
        items = [{"spec": x} if isinstance(x, str) else x for x in _as_list(v)]
        if not items:
            raise ValueError("at least one model is needed")
        return items

    @model_validator(mode="after")
    def _distinct_labels(self) -> Factors:
        _unique([m.label for m in self.models], "model labels")
        return self


def _as_list(v: Any) -> list[Any]:
    if isinstance(v, (list, tuple)):
        return list(v)
    return [v]


def _unique(values: list[str], what: str) -> list[str]:
    if not values:
        raise ValueError(f"{what}: at least one level is needed")
    if len(set(values)) != len(values):
        raise ValueError(f"{what}: duplicate levels in {values}")
    return values


class DomainSpec(_Model):
    """One domain of the experiment: its PDDL domain, optional annotated tasks, problem sets and
    demonstrations per visual level."""

    name: str
    domain: Path
    tasks: Path | None = None
    #: a folder with ``basic/ intermediate/ hard/`` subfolders, or level -> folder or file list
    problems: Path | dict[str, Path | list[Path]]
    #: visual level -> videos, frame folders, demonstration folders or folders of them
    #: (see :func:`vision2htn.demos.discover_demos`)
    demos: dict[str, Path | list[Path]] = Field(default_factory=dict)
    #: the few-shot example for ``withExample`` cells (default: the one shipped with the package)
    example: Path | None = None

    @field_validator("name")
    @classmethod
    def _name(cls, v: str) -> str:
        if not v or "_" in v or "/" in v:
            raise ValueError(f"domain name {v!r} must be non-empty, without '_' or '/'")
        return v

    @field_validator("demos", mode="before")
    @classmethod
    def _demo_levels(cls, v: Any) -> Any:
        if isinstance(v, dict):
            return {normalize_visual(k): x for k, x in v.items()}
        return v

    @field_validator("problems", mode="before")
    @classmethod
    def _problem_levels(cls, v: Any) -> Any:
        if isinstance(v, dict):
            bad = [k for k in v if k not in LEVELS]
            if bad:
                raise ValueError(f"unknown problem-set level(s) {bad} (expected {list(LEVELS)})")
        return v

    def demo_paths(self, visual: str) -> list[Path]:
        """The demonstrations of a visual level (``[]`` for ``null``)."""
        if visual == "null":
            return []
        v = self.demos.get(visual)
        if v is None:
            return []
        return list(v) if isinstance(v, list) else [v]

    def resolved(self, base: Path) -> DomainSpec:
        """The same spec with relative paths taken from ``base``."""

        def r(p: Path) -> Path:
            return p if p.is_absolute() else (base / p)

        def rl(p: Path | list[Path]) -> Path | list[Path]:
            return [r(x) for x in p] if isinstance(p, list) else r(p)

        problems = (
            {k: rl(v) for k, v in self.problems.items()}
            if isinstance(self.problems, dict)
            else r(self.problems)
        )
        return self.model_copy(
            update={
                "domain": r(self.domain),
                "tasks": r(self.tasks) if self.tasks is not None else None,
                "problems": problems,
                "demos": {k: rl(v) for k, v in self.demos.items()},
                "example": r(self.example) if self.example is not None else None,
            }
        )


class Concurrency(_Model):
    """How much runs at once: cells, model calls (cells in their learning stage) and planning
    (cells in their evaluation stage, each using ``EvaluationSettings.jobs`` processes)."""

    cells: int = Field(default=4, ge=1)
    model_calls: int = Field(default=4, ge=1)
    planning: int = Field(default=1, ge=1)
    #: at most this many model requests per minute per provider (e.g. ``{openai = 60}``),
    #: across all cells — and across all workers of a Dask cluster
    requests_per_minute: dict[str, float] = Field(default_factory=dict)


class EvaluationSettings(_Model):
    """The ``[evaluation]`` table: how each cell's domain is evaluated (``vision2htn.evaluate``).

    ``max_nodes`` is the search budget per problem (NODE_LIMIT when used up); with
    ``timeout = 0`` there is no deadline and each verdict is the same on every machine.
    ``memory_mb``: the memory each planner run may add to its worker (MEMOUT).  ``clock =
    "cpu"`` counts ``timeout`` in CPU seconds of the planner's process, so verdicts on a
    shared, loaded machine are those of a quiet one (embedded planner only).

    >>> EvaluationSettings(timeout=0, max_nodes=100_000).deadline
    >>> try:
    ...     EvaluationSettings(timeout=0)
    ... except ValidationError as exc:
    ...     print(exc.errors()[0]["msg"])
    Value error, timeout = 0 (no deadline) needs max_nodes, a search budget
    """

    planner: Literal["embedded", "panda"] = "embedded"
    #: seconds per problem; 0: no deadline (with ``max_nodes`` only)
    timeout: float = Field(default=60.0, ge=0)
    roots: Literal["auto", "marked", "top", "all"] = "auto"
    #: planner processes per evaluation (default: the CPU count)
    jobs: int | None = Field(default=None, ge=1)
    #: planner expansions per problem (NODE_LIMIT when used up; None: no budget)
    max_nodes: int | None = Field(default=None, ge=1)
    #: MiB each planner run may add to its worker's memory (MEMOUT; None: no limit)
    memory_mb: int | None = Field(default=None, ge=1)
    #: what ``timeout`` counts: elapsed (``"wall"``) or the planner process's CPU time
    clock: Literal["wall", "cpu"] = "wall"

    @model_validator(mode="after")
    def _limits(self) -> EvaluationSettings:
        if self.clock == "cpu" and self.planner != "embedded":
            raise ValueError(f"clock = 'cpu' is for the embedded planner; planner = "
                             f"{self.planner!r} has only a wall clock")
        if self.timeout == 0 and self.max_nodes is None:
            raise ValueError("timeout = 0 (no deadline) needs max_nodes, a search budget")
        if self.max_nodes is not None and self.planner != "embedded":
            raise ValueError("max_nodes is the embedded planner's search budget; "
                             f"planner = {self.planner!r} has only a timeout")
        return self

    @model_serializer(mode="wrap")
    def _dump(self, handler: SerializerFunctionWrapHandler) -> dict[str, Any]:
        # the limits added later appear only when set, so run-folder digests of configs
        # without them stay the same
        data: dict[str, Any] = handler(self)
        return {k: v for k, v in data.items()
                if (v is not None or k not in _NEW_EVALUATION_FIELDS)
                and not (k == "clock" and v == "wall")}

    @property
    def deadline(self) -> float | None:
        """The deadline per problem for ``vision2htn.evaluate`` (None: none)."""
        return self.timeout if self.timeout > 0 else None


_NEW_EVALUATION_FIELDS = frozenset({"max_nodes", "memory_mb"})


#: keys of ``[learn]`` that each cell sets itself, and where they belong instead
CELL_KEYS: dict[str, str] = {
    "cache": "set `cache` at the top level of the file (before the first [table]), not under [learn]",
    "cache_mode": "set `cache_mode` at the top level of the file (before the first [table]), not under [learn]",
    "seed": "each cell's seed is its repetition number; it cannot be set under [learn]",
    "model": "the models are the factor `models` under [factors]",
    "tasks": "the tasks are the domain's `tasks` and the factor `tasks`",
    "example": "the example is the domain's `example` and the factor `shots`/`example`",
    "demos": "the demonstrations are the domain's `demos`",
    "domain": "the domain is the `domain` of each [[domains]] entry",
    "out_dir": "each cell's run folder is RUN_DIR/cells/<id>/learn",
    "transport": "not a configuration value",
    "env": "not a configuration value",
    "progress": "not a configuration value",
}
# the fields of the first release: always in the dump, so run-folder digests stay the same
_LEGACY_LEARN_FIELDS = frozenset({"max_repairs", "repair_model", "fps", "max_frames"})


class LearnSettings(_Model):
    """Options passed to ``vision2htn.learn`` (only those set), by the flat names of
    :class:`vision2htn.learning.options.LearnOptions` — the one definition the CLI and the Python
    API use too.  Unknown keys are errors, so a typo (``max_repair``) fails ``--check`` instead of
    being ignored; the options each cell sets itself (``model``, ``seed``, ``cache``,
    ``cache_mode``) are rejected with where to set them instead (:data:`CELL_KEYS`)."""

    max_repairs: int | None = Field(default=None, ge=0)
    repair_model: str | None = None
    fps: float | None = Field(default=None, gt=0)
    max_frames: int | None = Field(default=None, ge=1)
    keyframes: bool | None = None
    max_side: int | None = Field(default=None, ge=16)
    jpeg_quality: int | None = Field(default=None, ge=1, le=100)
    backends: list[str] | None = None
    strict: bool | None = None
    max_output_tokens: int | None = Field(default=None, ge=1)
    temperature: float | None = Field(default=None, ge=0)
    #: the overall deadline of one model request, in seconds
    timeout: float | None = Field(default=None, gt=0)
    #: the deadline of all of one cell's model requests, in seconds
    run_timeout: float | None = Field(default=None, gt=0)
    #: the reply size limit in bytes (default 1 MB)
    max_reply_bytes: int | None = Field(default=None, ge=1)
    #: the semantic stage (see docs/learning.md)
    semantic: bool | None = None
    max_semantic_repairs: int | None = Field(default=None, ge=0)
    semantic_budget: float | None = Field(default=None, gt=0)
    semantic_max_nodes: int | None = Field(default=None, ge=1)
    max_insertions: int | None = Field(default=None, ge=0)
    roots: Literal["auto", "marked", "top", "all"] | None = None
    learner_options: dict[str, Any] | None = None

    @field_validator("repair_model")
    @classmethod
    def _repair_model(cls, v: str | None) -> str | None:
        if v is not None:
            _check_model_spec(v)
        return v

    @field_validator("backends")
    @classmethod
    def _backends(cls, v: list[str] | None) -> list[str] | None:
        if v is None:
            return v
        from .learning import BACKENDS

        bad = [b for b in v if b != "native" and b not in BACKENDS]
        if bad:
            raise ValueError(f"unknown validation backend(s) {bad}: use native, {', '.join(sorted(BACKENDS))}")
        return v

    @model_validator(mode="after")
    def _one_definition(self) -> LearnSettings:
        # every key is an option of learn() with the same constraints (a test keeps the two
        # definitions in step)
        from .learning.options import LearnOptions

        given = {k: v for k, v in self.kwargs().items() if k != "learner_options"}
        try:
            LearnOptions.from_flat(given)
        except ValueError as exc:
            raise ValueError(str(exc)) from None
        return self

    @model_serializer(mode="wrap")
    def _dump(self, handler: SerializerFunctionWrapHandler) -> dict[str, Any]:
        data: dict[str, Any] = handler(self)
        return {k: v for k, v in data.items() if v is not None or k in _LEGACY_LEARN_FIELDS}

    def kwargs(self) -> dict[str, Any]:
        return {k: v for k, v in self.model_dump().items() if v is not None}


class Cell(_Model):
    """One cell of the grid: a domain, one level of each factor, and a repetition (from 1)."""

    domain: str
    tasks: str
    visual: str
    model: str
    model_spec: str
    example: str
    repetition: int = Field(ge=1)

    @property
    def id(self) -> str:
        """``<domain>_<visual>_<model>_<tasks>_<example>_r<repetition>`` — the study's file-name
        scheme plus the repetition."""
        return (
            f"{self.domain}_{self.visual}_{self.model}_{self.tasks}_{self.example}_r{self.repetition}"
        )

    def factors(self) -> dict[str, str]:
        return {"tasks": self.tasks, "visual": self.visual, "model": self.model,
                "example": self.example}


class ExperimentConfig(_Model):
    """A whole experiment: domains × factor levels × repetitions."""

    name: str = "experiment"
    domains: list[DomainSpec]
    factors: Factors
    repetitions: int = Field(default=1, ge=1)
    concurrency: Concurrency = Field(default_factory=Concurrency)
    #: the model-reply cache (default ``RUN_DIR/cache.sqlite``)
    cache: Path | None = None
    #: the spelling of ``vision2htn learn --cache-mode`` and ``learn(cache_mode=)``; the older
    #: ``replay-only`` is read as ``replay``
    cache_mode: Literal["read-write", "replay", "off"] = "read-write"
    evaluation: EvaluationSettings = Field(default_factory=EvaluationSettings)
    learn: LearnSettings = Field(default_factory=LearnSettings)

    _source: Path | None = PrivateAttr(default=None)
    _lines: dict[tuple[str | int, ...], int] = PrivateAttr(default_factory=dict)

    @field_validator("cache_mode", mode="before")
    @classmethod
    def _cache_mode(cls, v: Any) -> Any:
        if isinstance(v, str):
            from .cache import CacheMode

            try:
                return CacheMode.parse(v).value
            except ValueError:
                return v  # the Literal's own error lists the choices
        return v

    @model_validator(mode="after")
    def _check(self) -> ExperimentConfig:
        _unique([d.name for d in self.domains], "domain names")
        if not self.domains:
            raise ValueError("at least one domain is needed")
        return self

    def cells(self) -> list[Cell]:
        """All cells in a fixed order: domain, visual, model, tasks, example, repetition."""
        out: list[Cell] = []
        for d in self.domains:
            for visual in self.factors.visual:
                for m in self.factors.models:
                    for tasks in self.factors.tasks:
                        for example in self.factors.example:
                            for rep in range(1, self.repetitions + 1):
                                out.append(Cell(domain=d.name, tasks=tasks, visual=visual,
                                                model=m.label, model_spec=m.spec,
                                                example=example, repetition=rep))
        return out

    def domain(self, name: str) -> DomainSpec:
        for d in self.domains:
            if d.name == name:
                return d
        raise KeyError(name)

    def digest(self) -> str:
        """A digest of everything that decides what a cell computes (not concurrency)."""
        data = self.model_dump(mode="json", exclude={"concurrency", "name"})
        text = json.dumps(data, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()

    def resolved(self, base: Path) -> ExperimentConfig:
        return self.model_copy(
            update={
                "domains": [d.resolved(base) for d in self.domains],
                "cache": (self.cache if self.cache is None or self.cache.is_absolute()
                          else base / self.cache),
            }
        )

    def where(self, *loc: str | int) -> str:
        """``FILE:LINE: `` of a key (or its nearest enclosing table) when the config was read
        from a file, else ``""``."""
        if self._source is None:
            return ""
        line = _line_of(self._lines, loc)
        return f"{self._source}:{line}: " if line else f"{self._source}: "

    def check_inputs(self, *, learner: bool = True) -> list[str]:
        """Problems that would make cells fail, each with the file and line of its key: missing
        or unreadable files, missing demonstrations and — for the default learner,
        ``vision2htn.learn`` (``learner``) — invalid PDDL domains and tasks, demonstration paths
        that hold none, model specs it cannot run, API keys that are missing or malformed (not checked
        for ``cache_mode = "replay"``)."""
        from .demos import DemosError, discover_demos
        from .learners import is_learner_spec

        issues: list[str] = []
        for i, d in enumerate(self.domains):
            for label, p in (("domain", d.domain), ("tasks", d.tasks), ("example", d.example)):
                if p is not None and not p.exists():
                    issues.append(f"{self.where('domains', i, label)}domain {d.name}: {label} file not found: {p}")
                elif learner and p is not None and label != "example":
                    problem = _parse_problem(p, "domain" if label == "domain" else "tasks")
                    if problem:
                        issues.append(f"{self.where('domains', i, label)}domain {d.name}: {problem}")
            probs = d.problems
            paths = [probs] if isinstance(probs, Path) else [
                x for v in probs.values() for x in (v if isinstance(v, list) else [v])]
            issues.extend(f"{self.where('domains', i, 'problems')}domain {d.name}: problems not found: {p}"
                          for p in paths if not p.exists())
            needs_frames = any(not is_learner_spec(m.spec) for m in self.factors.models)
            for visual in self.factors.visual:
                if visual == "null":
                    continue
                demos = d.demo_paths(visual)
                at = self.where("domains", i, "demos", visual)
                if not demos:
                    issues.append(f"{at}domain {d.name}: no demos given for visual level {visual!r}")
                missing = [p for p in demos if not p.exists()]
                issues.extend(f"{at}domain {d.name}: demos not found: {p}" for p in missing)
                if learner and demos and not missing:
                    try:
                        discover_demos(demos, frames=needs_frames)
                    except DemosError as exc:
                        issues.append(f"{at}domain {d.name}, visual level {visual}: {exc}")
        if learner:
            issues.extend(self._check_models())
        return issues

    def _check_models(self) -> list[str]:
        from .learners import is_learner_spec
        from .providers import (
            ProviderError,
            SpecError,
            checked_base_url,
            is_provider_spec,
            parse_spec,
            resolve_key,
        )

        issues: list[str] = []
        specs: list[tuple[tuple[str | int, ...], str]] = [
            (("factors", "models", j), m.spec) for j, m in enumerate(self.factors.models)
        ]
        if self.learn.repair_model:
            specs.append((("learn", "repair_model"), self.learn.repair_model))
        for loc, spec in specs:
            if is_learner_spec(spec):
                continue
            if not is_provider_spec(spec):
                issues.append(f"{self.where(*loc)}unknown model spec {spec!r}: expected a learner "
                              "(htn-maker) or PROVIDER:MODEL (openai, openai-responses, "
                              "anthropic, gemini, local)")
                continue
            if self.cache_mode == "replay":
                continue  # a replay needs no key and sends nothing
            try:
                parsed = parse_spec(spec)
                resolve_key(parsed)
                checked_base_url(parsed)
            except SpecError as exc:
                issues.append(f"{self.where(*loc)}{exc}")
            except ProviderError as exc:
                issues.append(f"{self.where(*loc)}{spec}: {exc.message}")
        return issues


def _parse_problem(path: Path, kind: Literal["domain", "tasks"]) -> str | None:
    """Why ``learn()`` would refuse this PDDL domain or tasks file (``None``: it would not)."""
    import hddl
    from hddl import Domain, TaskAnnotations

    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        return f"cannot read {path}: {exc}"
    parsed = hddl.load(text, kind=kind, filename=str(path))
    if kind == "domain" and (not isinstance(parsed.node, Domain) or not parsed.report.ok):
        return f"the PDDL domain {path} has errors:\n{parsed.report.to_text(summary=False)}"
    if kind == "tasks" and not isinstance(parsed.node, TaskAnnotations):
        return f"no annotated tasks in {path}:\n{parsed.report.to_text(summary=False)}"
    return None


# -- where a key is in the TOML text ------------------------------------------------------------

_BARE = r"[A-Za-z0-9_-]+"
_KEY = rf'(?:{_BARE}|"(?:[^"\\]|\\.)*"|\'[^\']*\')'
_DOTTED = re.compile(rf"^\s*({_KEY}(?:\s*\.\s*{_KEY})*)\s*=")
_HEADER = re.compile(rf"^\s*(\[\[?)\s*({_KEY}(?:\s*\.\s*{_KEY})*)\s*\]\]?")
_PART = re.compile(_KEY)


def _split_key(text: str) -> list[str]:
    return [p.strip("\"'") for p in _PART.findall(text)]


def _strip_strings(text: str) -> str:
    """``text`` with string contents and the comment removed (to count brackets)."""
    out, quote, i = [], "", 0
    while i < len(text):
        c = text[i]
        if quote:
            if c == "\\" and quote == '"':
                i += 2
                continue
            if c == quote:
                quote = ""
        elif c in "\"'":
            quote = c
        elif c == "#":
            break
        else:
            out.append(c)
        i += 1
    return "".join(out)


def toml_key_lines(text: str) -> dict[tuple[str | int, ...], int]:
    """The 1-based line of every table and key of a TOML document, by its path as pydantic
    reports it (``("domains", 0, "demos", "basic")``, ``("learn", "max_repair")``).

    >>> lines = toml_key_lines('name = "x"\\n[learn]\\nmax_repair = 3\\n[[domains]]\\nname = "bw"\\n')
    >>> lines[("learn", "max_repair")], lines[("domains", 0, "name")]
    (3, 5)
    """
    lines: dict[tuple[str | int, ...], int] = {}
    arrays: dict[tuple[str, ...], int] = {}
    table: tuple[str | int, ...] = ()
    depth = 0
    multiline: str | None = None

    def resolve(path: list[str], *, array: bool) -> tuple[str | int, ...]:
        out: list[str | int] = []
        for i, k in enumerate(path):
            out.append(k)
            prefix = tuple(path[: i + 1])
            if prefix in arrays and not (array and i == len(path) - 1):
                out.append(arrays[prefix])
        return tuple(out)

    for n, raw in enumerate(text.splitlines(), 1):
        if multiline is not None:
            if multiline in raw:
                multiline = None
            continue
        if depth > 0:
            plain = _strip_strings(raw)
            depth += plain.count("[") + plain.count("{") - plain.count("]") - plain.count("}")
            continue
        stripped = raw.strip()
        if not stripped or stripped.startswith("#"):
            continue
        header = _HEADER.match(raw)
        if header and not _DOTTED.match(raw):
            path = _split_key(header.group(2))
            if header.group(1) == "[[":
                key = tuple(path)
                arrays[key] = arrays.get(key, -1) + 1
                table = (*resolve(path, array=True), arrays[key])
            else:
                table = resolve(path, array=False)
            lines.setdefault(table, n)
            continue
        m = _DOTTED.match(raw)
        if not m:
            continue
        path_t = (*table, *_split_key(m.group(1)))
        lines.setdefault(path_t, n)
        value = raw[m.end():]
        for q in ('"""', "'''"):
            if value.count(q) % 2 == 1:
                multiline = q
        plain = _strip_strings(value)
        if "{" in plain:  # an inline table: its keys are on this line too
            for k in re.findall(rf"({_BARE})\s*=", plain):
                lines.setdefault((*path_t, k), n)
        depth = plain.count("[") + plain.count("{") - plain.count("]") - plain.count("}")
        depth = max(depth, 0)
    return lines


def _line_of(lines: dict[tuple[str | int, ...], int], loc: tuple[str | int, ...]) -> int | None:
    for end in range(len(loc), 0, -1):
        if loc[:end] in lines:
            return lines[loc[:end]]
    return None


def _table_model(loc: tuple[str | int, ...]) -> type[BaseModel] | None:
    """The model whose fields the table at ``loc`` holds."""
    models: dict[tuple[str | int, ...], type[BaseModel]] = {
        (): ExperimentConfig, ("factors",): Factors, ("learn",): LearnSettings,
        ("evaluation",): EvaluationSettings, ("concurrency",): Concurrency,
    }
    key = tuple("#" if isinstance(x, int) else x for x in loc)
    if key == ("domains", "#"):
        return DomainSpec
    return models.get(loc)


def _format_validation(path: Path, exc: ValidationError, text: str = "") -> str:
    import difflib

    lines_of = toml_key_lines(text) if text else {}
    lines = [f"{path}: invalid configuration ({exc.error_count()} error(s))"]
    for err in exc.errors():
        loc = tuple(err["loc"])
        where = ".".join(str(x) for x in loc) or "(top level)"
        msg = err["msg"]
        if err["type"] == "extra_forbidden" and loc and isinstance(loc[-1], str):
            key = loc[-1]
            if loc[:-1] == ("learn",) and key in CELL_KEYS:
                msg = f"not an option of [learn]: {CELL_KEYS[key]}"
            else:
                model = _table_model(loc[:-1])
                known = sorted(model.model_fields) if model is not None else []
                near = difflib.get_close_matches(key, known, n=1)
                hint = f"; did you mean {near[0]!r}?" if near else ""
                table = ".".join(str(x) for x in loc[:-1]) or "the top level"
                msg = f"unknown key {key!r} in {table}{hint} (known: {', '.join(known)})"
        line = _line_of(lines_of, loc) if lines_of else None
        prefix = f"{path}:{line}: " if line else "  "
        lines.append(f"{prefix}{where}: {msg}")
    return "\n".join(lines)


def load_config(path: str | Path) -> ExperimentConfig:
    """Read and validate an experiment TOML file; relative paths are resolved from its folder.

    Raises :class:`ConfigError` with the file, line and column of a TOML syntax error, or the
    fields of a validation error.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"{p}: cannot read: {exc.strerror or exc}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{p}: {exc}") from None
    try:
        cfg = ExperimentConfig.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(_format_validation(p, exc, text)) from None
    out = cfg.resolved(p.resolve().parent)
    out._source = p
    out._lines = toml_key_lines(text)
    return out
