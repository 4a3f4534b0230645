"""Plan verification, independent of the planner: :func:`verify`.

>>> from hddl.verify import verify
>>> callable(verify)
True
"""

from __future__ import annotations

from .check import verify

__all__ = ["verify"]
