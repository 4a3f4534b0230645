"""Plan verification, independent of the planner: :func:`verify`.

>>> from hddl.verification import verify
>>> callable(verify)
True

The package is named for its stage, not for the function: a subpackage ``hddl.verify`` would
replace the function ``hddl.verify`` as soon as anything imported it.

>>> import hddl, hddl.verification
>>> callable(hddl.verify)
True
"""

from __future__ import annotations

from .check import verify

__all__ = ["verify"]
