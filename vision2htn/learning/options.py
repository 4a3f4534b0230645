"""The options of :func:`vision2htn.learn`, grouped — the one definition that the Python API, the
``vision2htn learn`` command line and the ``[learn]`` table of experiment configs share.

Each group is a frozen pydantic model; :class:`LearnOptions` holds one of each.  Every option has
a unique flat name (``max_repairs``, ``fps``, ``semantic``), which is what ``learn(...,
max_repairs=3)``, ``--max-repairs 3`` and ``max_repairs = 3`` in TOML all spell; unknown names are
rejected with the list of known ones.

>>> o = LearnOptions.from_flat({"max_repairs": 2, "fps": 1.5, "semantic": False})
>>> o.repair.max_repairs, o.frames.fps, o.semantic.semantic, o.model.model
(2, 1.5, False, 'openai:gpt-5.4')
>>> sorted(LearnOptions.flat_names())[:4]
['backends', 'cache', 'cache_mode', 'fps']
>>> LearnOptions.from_flat({"max_repair": 2})  # doctest: +IGNORE_EXCEPTION_DETAIL
Traceback (most recent call last):
ValueError: unknown learn option 'max_repair' (did you mean max_repairs?) ...
"""

from __future__ import annotations

import difflib
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from ..cache import CacheMode, ReplyCache
from ..transport import RetryPolicy

__all__ = [
    "DEFAULT_MODEL",
    "CacheOptions",
    "FrameOptions",
    "LearnOptions",
    "ModelOptions",
    "RepairOptions",
    "SemanticOptions",
    "ValidationOptions",
]

DEFAULT_MODEL = "openai:gpt-5.4"


class _Group(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, arbitrary_types_allowed=True)


class FrameOptions(_Group):
    """How demonstrations become prompt images."""

    fps: float | None = Field(default=None, gt=0, description="sample frames at this rate (default: every frame)")
    keyframes: bool = Field(default=False, description="one frame per still segment")
    max_frames: int | None = Field(default=40, ge=1, description="frame budget over all demonstrations")
    max_side: int | None = Field(default=768, ge=16, description="longest frame side in pixels")
    jpeg_quality: int = Field(default=85, ge=1, le=100, description="JPEG quality of the frames")


class ModelOptions(_Group):
    """Which model, how it is sampled, and the time limits of its calls."""

    model: str = Field(
        default=DEFAULT_MODEL,
        description="openai:M, openai-responses:M, anthropic:M, gemini:M, local:M@URL, or htn-maker",
    )
    repair_model: str | None = Field(default=None, description="model for repairs (default: the model)")
    max_output_tokens: int = Field(default=16000, ge=1, description="output-token limit per call")
    temperature: float | None = Field(default=None, ge=0, description="sampling temperature")
    seed: int | None = Field(default=None, description="sampling seed, where the API has one")
    #: seconds per HTTP request; passed to the Transport that ``learn`` builds (when a transport
    #: is given, its own setting applies)
    #: the overall deadline of one HTTP request (connect, send, wait, the whole body)
    timeout: float | None = Field(default=None, gt=0, description="seconds per HTTP request, body included (default: 600)")
    #: the deadline of the whole run: of all its requests, retries and waits (the transport
    #: stops sending), and no new attempt starts after it
    run_timeout: float | None = Field(default=None, gt=0, description="seconds for the whole run: every request, retry and wait (default: none)")
    max_reply_bytes: int | None = Field(default=None, ge=1, description="reply size limit; a larger reply fails the attempt (default: 1000000)")
    retry: RetryPolicy | None = Field(default=None, description="retry policy of the calls")


class CacheOptions(_Group):
    """The reply cache."""

    cache: Path | ReplyCache | None = Field(
        default=None, description="reply cache (default: $VISION2HTN_CACHE or ~/.cache/vision2htn/replies.sqlite)"
    )
    cache_mode: CacheMode = Field(default=CacheMode.READ_WRITE, description="read-write, replay (no network) or off")

    @field_validator("cache_mode", mode="before")
    @classmethod
    def _mode(cls, v: Any) -> CacheMode:
        return CacheMode.parse(v)

    @field_validator("cache", mode="before")
    @classmethod
    def _path(cls, v: Any) -> Any:
        return Path(v) if isinstance(v, str) else v


class RepairOptions(_Group):
    """How many rounds of repair."""

    max_repairs: int = Field(default=5, ge=0, description="syntax repair rounds")
    max_semantic_repairs: int = Field(default=2, ge=0, description="semantic repair rounds (after the domain is valid)")


class ValidationOptions(_Group):
    """The syntactic checks."""

    backends: tuple[str, ...] = Field(
        default=("native",), description="validators after the native one: panda, hddl-parser"
    )
    strict: bool = Field(default=False, description="unused actions are errors")

    @field_validator("backends", mode="before")
    @classmethod
    def _backends(cls, v: Any) -> Any:
        items = [v] if isinstance(v, str) else list(v)
        return tuple(dict.fromkeys(["native", *items]))


class SemanticOptions(_Group):
    """The semantic stage: does a valid domain explain the demonstrations and solve their
    problems (see :mod:`vision2htn.learning.semantic`)."""

    #: None: on for model learners when a demonstration has a trace or problems are given
    semantic: bool | None = Field(default=None, description="run the semantic stage (default: when traces or problems exist)")
    semantic_budget: float = Field(default=10.0, gt=0, description="seconds for all semantic checks of one attempt (shared among them)")
    #: a node budget makes the stage's verdicts reproducible: no deadline, the same on every
    #: machine and under any load
    semantic_max_nodes: int | None = Field(default=None, ge=1, description="search expansions per semantic check, with no deadline, instead of semantic_budget (reproducible verdicts; default: the time budget)")
    max_insertions: int = Field(default=4, ge=0, description="inserted actions task insertion may use to name what is missing")
    roots: Literal["auto", "marked", "top", "all"] = Field(default="auto", description="root tasks of goal problems")


_GROUPS: dict[str, type[_Group]] = {
    "frames": FrameOptions,
    "model": ModelOptions,
    "cache": CacheOptions,
    "repair": RepairOptions,
    "validation": ValidationOptions,
    "semantic": SemanticOptions,
}


class LearnOptions(_Group):
    """All options of :func:`vision2htn.learn`, one group each."""

    frames: FrameOptions = FrameOptions()
    model: ModelOptions = ModelOptions()
    cache: CacheOptions = CacheOptions()
    repair: RepairOptions = RepairOptions()
    validation: ValidationOptions = ValidationOptions()
    semantic: SemanticOptions = SemanticOptions()

    @staticmethod
    def flat_names() -> dict[str, str]:
        """flat option name -> group name."""
        out: dict[str, str] = {}
        for group, cls in _GROUPS.items():
            for name in cls.model_fields:
                assert name not in out, f"option {name} defined twice"
                out[name] = group
        return out

    @staticmethod
    def fields() -> Iterator[tuple[str, str, Any]]:
        """(group, flat name, pydantic FieldInfo) of every option, in definition order."""
        for group, cls in _GROUPS.items():
            for name, info in cls.model_fields.items():
                yield group, name, info

    @classmethod
    def from_flat(cls, values: Mapping[str, Any], *, base: LearnOptions | None = None) -> LearnOptions:
        """Options from flat names (``{"max_repairs": 3}``) over ``base`` (default: the defaults).

        Raises :class:`ValueError` naming an unknown option (with the closest known one) or a
        bad value (with the option's name).
        """
        names = cls.flat_names()
        base = base or cls()
        per_group: dict[str, dict[str, Any]] = {}
        for key, value in values.items():
            group = names.get(key)
            if group is None:
                close = difflib.get_close_matches(key, list(names), n=1)
                hint = f" (did you mean {close[0]}?)" if close else ""
                raise ValueError(f"unknown learn option {key!r}{hint}; known: {', '.join(sorted(names))}")
            per_group.setdefault(group, {})[key] = value
        update: dict[str, Any] = {}
        for group, changes in per_group.items():
            current: _Group = getattr(base, group)
            try:
                update[group] = type(current).model_validate({**_own(current), **changes})
            except ValidationError as exc:
                err = exc.errors()[0]
                loc = ".".join(str(x) for x in err["loc"]) or group
                raise ValueError(f"learn option {loc}: {err['msg']}") from None
        return base.model_copy(update=update)

    def flat(self) -> dict[str, Any]:
        """Every option by its flat name (JSON-friendly values; the run record's ``settings``):
        credentials in a URL (``local:m@http://user:pw@host/v1``) are shown as ``***@``."""
        from ..providers import redact_url

        out: dict[str, Any] = {}
        for group in _GROUPS:
            g: _Group = getattr(self, group)
            for name in type(g).model_fields:
                v = getattr(g, name)
                if isinstance(v, ReplyCache):
                    v = str(v.path)
                elif isinstance(v, (Path, CacheMode)):
                    v = str(v.value if isinstance(v, CacheMode) else v)
                elif isinstance(v, tuple):
                    v = list(v)
                elif isinstance(v, BaseModel):
                    v = v.model_dump(mode="json")
                elif isinstance(v, str):
                    v = redact_url(v)
                out[name] = v
        return out


def _own(g: _Group) -> dict[str, Any]:
    """The group's set values as objects (model_dump would turn a ReplyCache or RetryPolicy
    into plain data)."""
    return {k: getattr(g, k) for k in g.model_fields_set}


# ----------------------------------------------------------------------------------------------
# the command line: one flag per option, generated from the fields above

#: options that have no flag (objects, not text)
_NO_FLAG = {"retry"}
#: flags spelt differently from the option name (kept for existing command lines)
_FLAG: dict[str, str] = {"backends": "--backend"}
#: further spellings of a flag
_ALIASES: dict[str, tuple[str, ...]] = {"timeout": ("--request-timeout",)}


def add_arguments(parser: Any, *, skip: Sequence[str] = ()) -> None:
    """Add a flag for every option to an ``argparse`` parser (``--max-repairs``, ``--no-semantic``,
    ``--backend`` repeatable, ...).  Flags not given are absent from the namespace, so
    :func:`from_args` keeps the defaults of :class:`LearnOptions` for them."""
    import argparse
    import typing

    groups: dict[str, Any] = {}
    for group, name, info in LearnOptions.fields():
        if name in _NO_FLAG or name in skip:
            continue
        title = " ".join((_GROUPS[group].__doc__ or group).strip().split("\n\n")[0].split())
        g = groups.get(group) or parser.add_argument_group(f"{group} options", title)
        groups[group] = g
        flag = _FLAG.get(name, "--" + name.replace("_", "-"))
        flags = (flag, *_ALIASES.get(name, ()))
        default = info.get_default(call_default_factory=True)
        shown = default.value if isinstance(default, CacheMode) else default
        plain = shown in (None, False) or isinstance(shown, tuple) or "default" in (info.description or "")
        help_text = info.description if plain else f"{info.description} (default: {shown})"
        kw: dict[str, Any] = {"dest": name, "default": argparse.SUPPRESS, "help": help_text}
        ann = info.annotation
        args = [a for a in typing.get_args(ann) if a is not type(None)] or [ann]
        if name == "backends":
            g.add_argument(*flags, action="append", metavar="NAME", **kw)
        elif ann is bool:
            g.add_argument(*flags, action="store_true", **kw)
        elif args == [bool]:
            g.add_argument(*flags, action=argparse.BooleanOptionalAction, **kw)
        elif ann is CacheMode:
            g.add_argument(*flags, choices=[m.value for m in CacheMode], **kw)
        elif typing.get_origin(ann) is Literal:
            g.add_argument(*flags, choices=list(typing.get_args(ann)), **kw)
        elif args[0] in (int, float):
            g.add_argument(*flags, type=args[0], metavar="N", **kw)
        else:
            g.add_argument(*flags, metavar="VALUE" if args[0] is str else "PATH", **kw)


def from_args(args: Any) -> LearnOptions:
    """The options given on a command line parsed with :func:`add_arguments`; ``ValueError``
    for a bad value (with the option's name)."""
    names = LearnOptions.flat_names()
    given = {k: v for k, v in vars(args).items() if k in names}
    return LearnOptions.from_flat(given)
