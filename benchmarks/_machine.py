"""The machine a benchmark ran on, as its JSON output records it (date, system, CPUs, Python,
load average)."""

from __future__ import annotations

import os
import platform
from datetime import datetime, timezone
from typing import Any


def machine() -> dict[str, Any]:
    """``{"date", "machine", "load"}``; ``load`` is None where the system has no load average."""
    info: dict[str, Any] = {"date": datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
                            "machine": f"{platform.system()} {platform.machine()}, "
                                       f"{os.cpu_count()} CPU(s), Python {platform.python_version()}"}
    try:
        info["load"] = [round(x, 2) for x in os.getloadavg()]
    except OSError:
        info["load"] = None
    return info
