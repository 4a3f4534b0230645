"""Frozen, slotted dataclasses that cost little to create at import.

``@dataclass(frozen=True, slots=True)`` of the standard library compiles six small functions for
every class (``__init__``, ``__repr__``, ``__eq__``, ``__hash__``, ``__setattr__``,
``__delattr__``), one ``exec`` each: for the ~45 node classes of :mod:`hddl.ast` and
:mod:`hddl.diagnostics` that was about 60 ms of every process that imports them.  The
:func:`dataclass` here makes the same classes -- real dataclasses (``dataclasses.fields``,
``replace``, ``asdict`` and ``is_dataclass`` work, ``__dataclass_params__`` says frozen), with
``__slots__``, ``__match_args__``, equality and hashing over the fields with ``compare=True``,
``FrozenInstanceError`` on assignment, ``__post_init__``, pickling and ``copy`` -- but lets the
standard library do only the part that compiles nothing, and generates ``__init__``,
``__repr__``, ``__eq__`` and ``__hash__`` of all classes made so far in one compilation, the
first time one of them is needed (usually the first node created).  That compilation (about
10 ms for the AST's classes) is itself kept in the per-user cache (:mod:`hddl.usercache`): the
code object, ``marshal``-ed under the generated source text and the Python version, is read
back instead of compiled (``HDDL_NO_PARSER_CACHE=1`` turns it off with the parser's caches).

Modules use it under the standard name, so the type checker still sees the standard decorator::

    if TYPE_CHECKING:
        from dataclasses import dataclass
    else:
        from .frozen import dataclass

>>> from hddl.frozen import dataclass
>>> from dataclasses import field, replace, FrozenInstanceError
>>> @dataclass(frozen=True, slots=True)
... class Point:
...     x: int
...     y: int = 0
...     note: str = field(default="", compare=False)
>>> p = Point(1, note="a")
>>> p, p == Point(1), hash(p) == hash(Point(1)), replace(p, y=2)
(Point(x=1, y=0, note='a'), True, True, Point(x=1, y=2, note='a'))
>>> try:
...     p.x = 3
... except FrozenInstanceError as e:
...     print("frozen:", e)
frozen: cannot assign to field 'x'
"""

from __future__ import annotations

import dataclasses
import threading
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, TypeVar

if TYPE_CHECKING:
    from typing_extensions import dataclass_transform
else:

    def dataclass_transform(**_: Any) -> Any:
        return lambda f: f

__all__ = ["dataclass"]

C = TypeVar("C", bound=type)

#: fields, ``__slots__`` and ``__match_args__`` from the standard library, nothing compiled
_METADATA = dataclasses.dataclass(slots=True, init=False, repr=False, eq=False)


@dataclasses.dataclass(frozen=True, slots=True)
class _Prototype:
    """A standard frozen, slotted dataclass: its ``__dataclass_params__`` describe ours."""


@dataclasses.dataclass(slots=True)
class _MutablePrototype:
    """A standard slotted dataclass (not frozen): its ``__dataclass_params__`` describe ours."""


_PARAMS = _Prototype.__dataclass_params__  # type: ignore[attr-defined]
_MUTABLE_PARAMS = _MutablePrototype.__dataclass_params__  # type: ignore[attr-defined]
_GENERATED = ("__init__", "__repr__", "__eq__", "__hash__")
_LOCK = threading.Lock()
_pending: list[type] = []
_MISSING = dataclasses.MISSING


class _HasFactory:
    """The default of a parameter whose field has a ``default_factory``."""

    def __repr__(self) -> str:
        return "<factory>"


_HAS_FACTORY = _HasFactory()


@dataclass_transform(frozen_default=True, field_specifiers=(dataclasses.field, dataclasses.Field))
def dataclass(cls: C | None = None, /, *, frozen: bool = False, slots: bool = False) -> Any:
    """``dataclasses.dataclass(frozen=True, slots=True)`` or ``dataclasses.dataclass(slots=True)``,
    made cheaply (see the module).

    Only these two are supported: anything else is a ``TypeError``.  A slotted dataclass that
    is not frozen is as the standard library makes it: its fields are assigned as attributes,
    it compares by its fields, it is unhashable unless it defines ``__hash__``, and its repr
    guards against a cycle.
    """
    if not slots:
        raise TypeError("hddl.frozen.dataclass makes slotted dataclasses only: pass slots=True "
                        "(and frozen=True for a frozen one)")

    def wrap(c: C) -> C:
        return _make(c, frozen)

    return wrap if cls is None else wrap(cls)


def _make(cls: C, frozen: bool = True) -> C:
    for name in ("__setattr__", "__delattr__"):
        if frozen and name in cls.__dict__:  # as the standard library refuses
            raise TypeError(f"Cannot overwrite attribute {name} in class {cls.__name__}")
    # a class with its own __eq__ has __hash__ = None in its body: the standard library still
    # adds the fields' hash to a frozen class then, and so does this
    own = {name for name in _GENERATED if cls.__dict__.get(name) is not None}
    # not frozen: unhashable, unless the class defines __hash__ itself (the standard library's
    # rule: a `__hash__ = None` that comes with an own __eq__ is not an explicit hash)
    d = cls.__dict__
    explicit_hash = "__hash__" in d and not (d["__hash__"] is None and "__eq__" in d)
    if not frozen:
        own.add("__hash__")
    undocumented = cls.__dict__.get("__doc__") is None
    if undocumented:
        # else the standard library would compute the doc from inspect.signature (slow), and
        # before __init__ exists (wrong); finish() writes the same text as it would
        cls.__doc__ = ""
    out: Any = _METADATA(cls)
    out._hddl_undocumented = undocumented
    names = tuple(f.name for f in dataclasses.fields(out))
    # ClassVar and InitVar pseudo-fields are in __dataclass_fields__ too; fields() leaves them out
    if any("InitVar" in str(f.type) for n, f in out.__dataclass_fields__.items() if n not in names):
        raise TypeError(f"{cls.__name__}: InitVar fields are not supported by hddl.frozen.dataclass")
    out._hddl_fields = names
    out._hddl_frozen = frozen
    if frozen:
        out.__dataclass_params__ = _PARAMS
        out.__setattr__ = _frozen_setattr
        out.__delattr__ = _frozen_delattr
        if "__getstate__" not in cls.__dict__:
            out.__getstate__ = _getstate
            out.__setstate__ = _setstate
    else:
        out.__dataclass_params__ = _MUTABLE_PARAMS
        if not explicit_hash:
            out.__hash__ = None
    out._hddl_own = frozenset(own)  # the methods the class defines itself: not generated
    for name in _GENERATED:
        if name not in own:
            setattr(out, name, _PLACEHOLDERS[name])
    with _LOCK:
        _pending.append(out)
    return out  # type: ignore[no-any-return]


def _frozen_setattr(self: object, name: str, value: object) -> None:
    raise dataclasses.FrozenInstanceError(f"cannot assign to field {name!r}")


def _frozen_delattr(self: object, name: str) -> None:
    raise dataclasses.FrozenInstanceError(f"cannot delete field {name!r}")


def _getstate(self: Any) -> list[Any]:
    return [getattr(self, name) for name in self._hddl_fields]


def _setstate(self: Any, state: list[Any]) -> None:
    for name, value in zip(self._hddl_fields, state, strict=True):
        object.__setattr__(self, name, value)


def _placeholder(name: str) -> Callable[..., Any]:
    def method(self: Any, *args: Any, **kwargs: Any) -> Any:
        finish()
        return getattr(type(self), name)(self, *args, **kwargs)

    method.__name__ = name
    return method


_PLACEHOLDERS = {name: _placeholder(name) for name in _GENERATED}


def finish() -> None:
    """Generate the methods of every class made so far, in one compilation (idempotent)."""
    with _LOCK:
        classes = list(_pending)
        _pending.clear()
        if not classes:
            return
        namespace: dict[str, Any] = {"_set": object.__setattr__, "_HAS_FACTORY": _HAS_FACTORY}
        lines: list[str] = []
        try:
            for i, cls in enumerate(classes):
                lines.extend(_source(i, cls, namespace))
            exec(_compiled("\n".join(lines), f"<hddl.frozen: {len(classes)} classes>", len(classes)), namespace)
        except BaseException:
            _pending[:0] = classes  # not half made: the next use raises again, no endless retry
            raise
        for i, cls in enumerate(classes):
            for name in _GENERATED:
                if name in cls._hddl_own:  # type: ignore[attr-defined]
                    continue
                fn = namespace[f"_{name.strip('_')}_{i}"]
                fn.__name__ = name
                fn.__qualname__ = f"{cls.__qualname__}.{name}"
                fn.__module__ = cls.__module__
                if name == "__init__":
                    fn.__annotations__ = {f.name: f.type for f in dataclasses.fields(cls) if f.init}
                    fn.__annotations__["return"] = None
                if name == "__repr__" and not cls._hddl_frozen:  # type: ignore[attr-defined]
                    import reprlib

                    fn = reprlib.recursive_repr()(fn)  # '...' for a cycle, as the standard library
                setattr(cls, name, fn)
            if cls._hddl_undocumented:  # type: ignore[attr-defined]
                cls.__doc__ = cls.__name__ + _signature(cls)


#: a compilation of fewer classes (a test's, a notebook's) is not worth a file of its own
_CACHE_FROM = 4
_CACHE_MAGIC = "hddl-frozen-code-1"


def _compiled(source: str, filename: str, classes: int) -> Any:
    """``compile(source, filename, "exec")``, read from the per-user cache where it is there
    (the file holds the source and the Python version it was compiled from: anything else, or
    a file that cannot be read, is compiled again)."""
    if classes < _CACHE_FROM:
        return compile(source, filename, "exec")
    import marshal
    import sys

    from .usercache import cache_dir

    path = None
    d = cache_dir()
    if d is not None:
        import zlib

        path = d / f"frozen-{zlib.crc32(source.encode('utf-8', 'surrogatepass')):08x}.marshal"
        try:
            with open(path, "rb") as f:
                got = marshal.loads(f.read())
            magic, tag, name, text, code = got
            if (magic, tag, name, text) == (_CACHE_MAGIC, sys.implementation.cache_tag, filename, source):
                from .usercache import mark_used

                mark_used(path)
                return code
        except Exception:  # missing, corrupt, another Python's: compiled below (and replaced)
            pass
    code = compile(source, filename, "exec")
    if path is not None:
        import contextlib

        from .usercache import atomic_write_bytes

        # a read-only or full disk: compiled every time
        with contextlib.suppress(OSError, ValueError):
            atomic_write_bytes(path, marshal.dumps((_CACHE_MAGIC, sys.implementation.cache_tag, filename, source, code)))
    return code


def _signature(cls: type) -> str:
    """The text of ``inspect.signature(cls)``, for the doc the standard library would write."""
    params: list[str] = []
    star = False
    for f in dataclasses.fields(cls):
        if not f.init:
            continue
        if f.kw_only is True and not star:
            params.append("*")
            star = True
        text = f"{f.name}: {f.type!r}" if isinstance(f.type, str) else f"{f.name}: {getattr(f.type, '__name__', f.type)}"
        if f.default is not _MISSING:
            text += f" = {f.default!r}"
        elif f.default_factory is not _MISSING:
            text += " = <factory>"
        params.append(text)
    return f"({', '.join(params)})"


def _source(i: int, cls: type, namespace: dict[str, Any]) -> list[str]:
    """The source of the generated methods of class number `i`; defaults go in `namespace`."""
    fields = dataclasses.fields(cls)
    own = cls._hddl_own  # type: ignore[attr-defined]
    lines: list[str] = []
    if "__init__" not in own:
        positional: list[str] = []
        keyword: list[str] = []
        body: list[str] = []
        for f in fields:
            has_default = f.default is not _MISSING
            has_factory = f.default_factory is not _MISSING
            if has_default:
                namespace[f"_d{i}_{f.name}"] = f.default
            if has_factory:
                namespace[f"_f{i}_{f.name}"] = f.default_factory
            if f.init:
                param = f.name
                if has_default:
                    param += f"=_d{i}_{f.name}"
                elif has_factory:
                    param += "=_HAS_FACTORY"
                (keyword if f.kw_only is True else positional).append(param)
                value = (f"_f{i}_{f.name}() if {f.name} is _HAS_FACTORY else {f.name}"
                         if has_factory else f.name)
            elif has_default:
                value = f"_d{i}_{f.name}"
            elif has_factory:
                value = f"_f{i}_{f.name}()"
            else:
                continue
            if cls._hddl_frozen:  # type: ignore[attr-defined]
                body.append(f"    _set(self, {f.name!r}, {value})")
            else:
                body.append(f"    self.{f.name} = {value}")
        if hasattr(cls, "__post_init__"):
            body.append("    self.__post_init__()")
        params = ", ".join(["self", *positional, *(["*", *keyword] if keyword else [])])
        lines += [f"def _init_{i}({params}):", *(body or ["    pass"])]
    compared = [f.name for f in fields if f.compare]
    mine = "".join(f"self.{n}," for n in compared)
    if "__eq__" not in own:
        theirs = "".join(f"other.{n}," for n in compared)
        lines += [f"def _eq_{i}(self, other):",
                  "    if other.__class__ is self.__class__:",
                  f"        return ({mine}) == ({theirs})",
                  "    return NotImplemented"]
    if "__hash__" not in own:
        hashed = "".join(f"self.{f.name}," for f in fields if (f.compare if f.hash is None else f.hash))
        lines += [f"def _hash_{i}(self):", f"    return hash(({hashed}))"]
    if "__repr__" not in own:
        shown = ", ".join(f"{f.name}={{self.{f.name}!r}}" for f in fields if f.repr)
        lines += [f"def _repr_{i}(self):", f"    return self.__class__.__qualname__ + f'({shown})'"]
    return lines
