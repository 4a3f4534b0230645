"""A request rate per model provider, held across threads or across the workers of a Dask
cluster, so that an experiment grid never sends more than the provider allows.

The limiter spaces requests evenly (a token bucket of depth one, in the form of the generic
cell rate algorithm): each request takes the next free slot, ``60 / requests_per_minute``
seconds after the previous one, and waits for it.  :class:`RateLimit` keeps the slot in this
process; :class:`DaskRateLimit` keeps it on the Dask scheduler (a ``distributed.Lock`` and
``distributed.Variable`` per provider), so every worker of the cluster shares it.  Both are
callables ``limit(provider)`` that the transport calls before each HTTP request; providers
without a rate pass at once.

>>> waits = []
>>> clock = iter([0.0, 0.0, 0.0])
>>> limit = RateLimit({"openai": 60}, sleep=waits.append, now=lambda: next(clock))
>>> limit("openai"); limit("openai"); limit("anthropic")
>>> waits
[1.0]
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Mapping
from typing import Any

__all__ = ["DaskRateLimit", "RateLimit"]


def _interval(rates: Mapping[str, float], provider: str) -> float | None:
    rate = rates.get(provider.lower())
    return None if not rate or rate <= 0 else 60.0 / rate


class RateLimit:
    """Requests per minute per provider, shared by the threads of this process."""

    def __init__(self, requests_per_minute: Mapping[str, float], *,
                 sleep: Callable[[float], None] = time.sleep,
                 now: Callable[[], float] = time.monotonic) -> None:
        self.rates = {k.lower(): float(v) for k, v in requests_per_minute.items()}
        self._next: dict[str, float] = {}
        self._lock = threading.Lock()
        self._sleep = sleep
        self._now = now

    def __call__(self, provider: str) -> None:
        step = _interval(self.rates, provider)
        if step is None:
            return
        with self._lock:
            now = self._now()
            slot = max(now, self._next.get(provider.lower(), now))
            self._next[provider.lower()] = slot + step
        if slot > now:
            self._sleep(slot - now)


class DaskRateLimit:
    """Requests per minute per provider, shared by every worker of a Dask cluster (it pickles
    to its rates and name; the lock and the slot live on the scheduler).

    ``journal``: a file (which every worker sees) to which each granted slot is appended as a
    line ``provider<TAB>slot`` (wall-clock seconds), for an audit of the rate the grid kept:
    the slots are what the limiter promises, whatever delays a loaded machine adds between a
    slot and the request's arrival.
    """

    def __init__(self, requests_per_minute: Mapping[str, float], name: str = "vision2htn",
                 journal: str | None = None) -> None:
        self.rates = {k.lower(): float(v) for k, v in requests_per_minute.items()}
        self.name = name
        self.journal = journal

    def _key(self, provider: str) -> str:
        return f"{self.name}-rate-{provider.lower()}"

    def prime(self, client: Any) -> None:
        """Create the providers' slots on the scheduler (before any worker asks for one)."""
        from distributed import Variable

        for provider in self.rates:
            Variable(self._key(provider), client=client).set(0.0)

    def __call__(self, provider: str) -> None:
        step = _interval(self.rates, provider)
        if step is None:
            return
        from distributed import Lock, Variable

        key = self._key(provider)
        # wall-clock time: the workers' monotonic clocks are not comparable
        with Lock(key):
            var: Any = Variable(key)
            now = time.time()
            try:  # primed by the client; a slot nobody created starts now
                last = float(var.get(timeout=30))
            except (TimeoutError, ValueError, TypeError):
                last = now
            slot = max(now, last)
            var.set(slot + step)
            if self.journal is not None:  # under the lock: lines in slot order
                with open(self.journal, "a", encoding="utf-8") as f:
                    f.write(f"{provider.lower()}\t{slot!r}\n")
        if slot > now:
            time.sleep(slot - now)
