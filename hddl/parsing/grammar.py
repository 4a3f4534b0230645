"""The grammar: ``grammars/hddl.lark``, the single source of both parsers' tables.

Lark builds its LALR parser from this text (:mod:`hddl.parsing.lark_build`); the plain tables
the integer driver runs on (:mod:`hddl.parsing.tables`) are taken from that parser and cached
under a key that holds this text, so an edit of the file rebuilds both.
"""

from __future__ import annotations

import os

__all__ = ["START_RULES", "grammar_text"]

#: the start rules: a whole file, and the pieces the reader parses one by one
START_RULES = ["file", "define_head", "domain_item", "problem_item", "tasks_item"]

_PACKAGE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def grammar_text() -> str:
    """The grammar: ``hddl/grammars/hddl.lark`` in an installed wheel, else the repository's
    ``grammars/hddl.lark`` (editable install, source checkout), else the package data through
    :mod:`importlib.resources` (a zipped install)."""
    for path in (os.path.join(_PACKAGE, "grammars", "hddl.lark"),
                 os.path.join(os.path.dirname(_PACKAGE), "grammars", "hddl.lark")):
        if os.path.isfile(path):
            with open(path, encoding="utf-8") as f:
                return f.read()
    import importlib.resources  # pragma: no cover - zipped installs only

    return importlib.resources.files("hddl").joinpath("grammars/hddl.lark").read_text(encoding="utf-8")  # pragma: no cover
