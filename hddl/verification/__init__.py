"""Plan verification, independent of the planner: :func:`verify`.

>>> from hddl.verification import verify
>>> callable(verify)
True

Importing this package makes Python set the attribute ``hddl.verify`` to the package itself
(overriding the lazily bound function), so the package is made callable and forwards to
:func:`verify`: ``hddl.verify(domain, problem, plan)`` works however it was imported.

>>> import hddl, hddl.verify
>>> callable(hddl.verify)
True
"""

from __future__ import annotations

from .check import verify

__all__ = ["verify"]
