"""Adapters for external HDDL tools: PANDA (``pandaPIparser``, ``pandaPIgrounder``,
``pandaPIengine``) and HDDL-Parser (``hddl_analyzer``).

Every tool is run through :mod:`hddl.backends.process` (no shell, a time limit, temporary folders
removed); its messages become :class:`~hddl.diagnostics.Diagnostic`\\ s (codes H950-H961) and the
PANDA planning chain returns a :class:`~hddl.planner.result.PlanResult`.  Tools are found on
``PATH`` or through environment variables (``HDDL_PANDA_PARSER``, ``HDDL_PANDA_GROUNDER``,
``HDDL_PANDA_ENGINE``, ``HDDL_ANALYZER``).
"""

from __future__ import annotations

