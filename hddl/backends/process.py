"""The one way the toolkit runs external programs: no shell, a time limit that kills the whole
process group, output captured as text, temporary folders removed afterwards.

>>> import sys
>>> r = run([sys.executable, "-c", "print('hi')"], timeout=10)
>>> r.status.value, r.stdout.strip()
('ok', 'hi')
"""

from __future__ import annotations

import enum
import os
import shutil
import signal
import subprocess
import tempfile
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from ..ast import Domain, Problem

__all__ = ["RunResult", "RunStatus", "find_tool", "materialize", "run", "workdir"]


class RunStatus(str, enum.Enum):
    OK = "ok"  # the program ran to its end (whatever its exit code)
    TIMEOUT = "timeout"
    NOT_STARTED = "not-started"  # missing, not executable, or the OS refused


@dataclass(frozen=True, slots=True)
class RunResult:
    status: RunStatus
    returncode: int | None
    stdout: str
    stderr: str
    seconds: float
    error: str = ""

    @property
    def output(self) -> str:
        """stdout and stderr together (stdout first)."""
        return self.stdout + ("\n" if self.stdout and self.stderr else "") + self.stderr


def find_tool(env_var: str, *names: str) -> str | None:
    """The executable named by `env_var`, else the first of `names` on PATH, else None.

    An env var that names a missing or non-executable file gives None rather than silently
    falling back to PATH, so a misconfiguration is noticed.
    """
    value = os.environ.get(env_var)
    if value:
        p = Path(value).expanduser()
        if p.is_file() and os.access(p, os.X_OK):
            return str(p)
        found = shutil.which(value)
        return found
    for n in names:
        found = shutil.which(n)
        if found:
            return found
    return None


def run(argv: Sequence[str], *, timeout: float, cwd: str | os.PathLike[str] | None = None) -> RunResult:
    """Run `argv` (no shell) for at most `timeout` seconds; on timeout the process group is
    killed.  Never raises for a failing program."""
    start = time.monotonic()
    try:
        proc = subprocess.Popen(
            list(argv),
            cwd=cwd,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            start_new_session=True,  # its own process group, so a timeout kills its children too
        )
    except OSError as e:
        return RunResult(RunStatus.NOT_STARTED, None, "", "", 0.0, f"cannot run {argv[0]}: {e.strerror or e}")
    try:
        out, err = proc.communicate(timeout=max(0.001, timeout))
        status = RunStatus.OK
    except subprocess.TimeoutExpired:
        _kill_group(proc)
        out, err = proc.communicate()
        status = RunStatus.TIMEOUT
    return RunResult(
        status,
        proc.returncode,
        out.decode("utf-8", errors="replace"),
        err.decode("utf-8", errors="replace"),
        time.monotonic() - start,
    )


def _kill_group(proc: subprocess.Popen[bytes]) -> None:
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        proc.kill()


@contextmanager
def workdir(prefix: str = "hddl-") -> Iterator[Path]:
    """A temporary folder, removed with everything in it on exit."""
    d = tempfile.mkdtemp(prefix=prefix)
    try:
        yield Path(d)
    finally:
        shutil.rmtree(d, ignore_errors=True)


def materialize(x: object, folder: Path, name: str) -> tuple[Path, str | None]:
    """A file for an input given as an AST, HDDL text or a path.

    Returns the path to hand to the tool and the display name for messages (the original path,
    or None when the file was written here).
    """
    if isinstance(x, Domain | Problem):
        from ..writer import dumps

        p = folder / name
        p.write_text(dumps(x), encoding="utf-8")
        return p, None
    if isinstance(x, os.PathLike) or (isinstance(x, str) and "(" not in x and "\n" not in x):
        return Path(os.fspath(x)).resolve(), os.fspath(x)
    if isinstance(x, str):
        p = folder / name
        p.write_text(x, encoding="utf-8")
        return p, None
    raise TypeError(f"expected an AST, HDDL text or a path, got {type(x).__name__}")
