"""Root tasks of a domain: the compound tasks a problem may start from.

Generated domains rarely say which of their tasks are meant as entry points.  Three readings:

``marked``
    tasks whose name contains ``root`` (case-insensitive) or that carry a ``; ROOT TASK`` comment
    (:attr:`hddl.Task.is_marked_root`);
``top``
    tasks that occur as a subtask of no method (the sources of the task decomposition graph);
``all``
    every declared compound task.

``auto`` takes the first non-empty of ``marked``, ``top`` and ``all`` -- some generated domains
mark nothing and use every task as a subtask somewhere.

>>> import hddl
>>> d = hddl.Domain("d", tasks=(hddl.Task("deliver"), hddl.Task("go")),
...     methods=(hddl.Method("m", (), "deliver", (), hddl.TaskNetwork((hddl.Subtask("go"),))),))
>>> [t.name for t in root_tasks(d)]
['deliver']
>>> [t.name for t in root_tasks(d, "all")]
['deliver', 'go']
"""

from __future__ import annotations

from typing import Literal

from .ast import Domain, Task, key

__all__ = ["ROOT_MODES", "RootMode", "root_tasks"]

RootMode = Literal["auto", "marked", "top", "all"]

#: the accepted values of ``mode``
ROOT_MODES: tuple[str, ...] = ("auto", "marked", "top", "all")


def _marked(domain: Domain) -> list[Task]:
    return [t for t in domain.tasks if t.is_marked_root]


def _top(domain: Domain) -> list[Task]:
    used = {key(s.task) for m in domain.methods for s in m.network.subtasks}
    return [t for t in domain.tasks if key(t.name) not in used]


def root_tasks(domain: Domain, mode: RootMode | str = "auto") -> list[Task]:
    """The domain's root tasks in source order, chosen by ``mode`` (see the module docstring).

    Raises :class:`ValueError` for an unknown ``mode``.

    >>> import hddl
    >>> d = hddl.Domain("d", tasks=(hddl.Task("a"), hddl.Task("root-b")))
    >>> [t.name for t in root_tasks(d, "marked")], [t.name for t in root_tasks(d, "top")]
    (['root-b'], ['a', 'root-b'])
    """
    if mode == "marked":
        return _marked(domain)
    if mode == "top":
        return _top(domain)
    if mode == "all":
        return list(domain.tasks)
    if mode == "auto":
        return _marked(domain) or _top(domain) or list(domain.tasks)
    raise ValueError(f"unknown root-task mode {mode!r}; expected one of {', '.join(ROOT_MODES)}")
