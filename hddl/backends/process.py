"""The one way the toolkit runs external programs: no shell, a time limit that kills the whole
process group, output captured as text, temporary folders removed afterwards.  The program's
CPU time is measured (``RunResult.cpu_seconds``) and can be limited (``cpu_limit``).

>>> import sys
>>> r = run([sys.executable, "-c", "print('hi')"], timeout=10)
>>> r.status.value, r.stdout.strip()
('ok', 'hi')
"""

from __future__ import annotations

import contextlib
import enum
import math
import os
import shutil
import signal
import subprocess
import tempfile
import threading
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import IO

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
    #: user + system CPU seconds of the program and of the children it waited for (None where
    #: the platform has no ``os.wait4``)
    cpu_seconds: float | None = None

    @property
    def cpu_exceeded(self) -> bool:
        """Killed by its CPU-time limit (SIGXCPU at the soft limit, SIGKILL at the hard one)."""
        xcpu = getattr(signal, "SIGXCPU", None)
        return self.returncode is not None and xcpu is not None and self.returncode in (-xcpu, -signal.SIGKILL)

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


def run(
    argv: Sequence[str],
    *,
    timeout: float,
    cwd: str | os.PathLike[str] | None = None,
    cpu_limit: float | None = None,
) -> RunResult:
    """Run `argv` (no shell) for at most `timeout` wall-clock seconds; on timeout the process
    group is killed.  Never raises for a failing program.

    `cpu_limit` caps the program's CPU time (``RLIMIT_CPU``, whole seconds rounded up: SIGXCPU
    at the limit, SIGKILL a second later; see :attr:`RunResult.cpu_exceeded`).  The CPU time
    is taken from the program's own exit (``os.wait4``), so concurrent runs in other threads
    do not blur it.
    """
    start = time.monotonic()
    preexec = None
    limit: tuple[int, int] | None = None
    if cpu_limit is not None:
        import resource

        seconds = max(1, math.ceil(cpu_limit))
        limit = (seconds, seconds + 1)
        if not hasattr(resource, "prlimit"):

            def preexec() -> None:  # in the child, between fork and exec
                resource.setrlimit(resource.RLIMIT_CPU, (seconds, seconds + 1))

    try:
        proc = subprocess.Popen(
            list(argv),
            cwd=cwd,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            start_new_session=True,  # its own process group, so a timeout kills its children too
            preexec_fn=preexec,
        )
    except (OSError, subprocess.SubprocessError) as e:
        why = e.strerror if isinstance(e, OSError) and e.strerror else str(e)
        return RunResult(RunStatus.NOT_STARTED, None, "", "", 0.0, f"cannot run {argv[0]}: {why}")
    if limit is not None and preexec is None:
        # set from here rather than in a preexec_fn (unsafe in a process with threads); the
        # limit counts the CPU time the child used before it was set too
        import resource

        with contextlib.suppress(ProcessLookupError):  # it has ended already
            resource.prlimit(proc.pid, resource.RLIMIT_CPU, limit)
    if not hasattr(os, "wait4"):
        return _communicate(proc, timeout, start)
    status = RunStatus.OK
    reaped: list[tuple[int, float | None]] = []
    outputs: dict[str, bytes] = {}

    def reap() -> None:
        try:
            _, code, usage = os.wait4(proc.pid, 0)
        except ChildProcessError:  # reaped elsewhere (a SIGCHLD handler): no status, no CPU time
            reaped.append((proc.returncode if proc.returncode is not None else -1, None))
            return
        reaped.append((os.waitstatus_to_exitcode(code), usage.ru_utime + usage.ru_stime))

    def drain(name: str, stream: IO[bytes]) -> None:
        outputs[name] = stream.read()

    threads = [threading.Thread(target=drain, args=(n, st), daemon=True)
               for n, st in (("out", proc.stdout), ("err", proc.stderr)) if st is not None]
    waiter = threading.Thread(target=reap, daemon=True)
    for t in (*threads, waiter):
        t.start()
    waiter.join(max(0.001, timeout))
    if waiter.is_alive():
        _kill_group(proc)
        status = RunStatus.TIMEOUT
        waiter.join()
    elif threads:
        # the program ended; what it left running in its group is ended with it, so that an
        # orphan holding the pipes open cannot keep this call waiting
        left = max(0.001, timeout - (time.monotonic() - start))
        threads[0].join(left)
        if any(t.is_alive() for t in threads):
            _kill_group(proc)
    for t in threads:
        t.join()
    code, cpu = reaped[0]
    proc.returncode = code  # reaped here, not by Popen.wait
    for st in (proc.stdout, proc.stderr):
        if st is not None:
            st.close()
    return RunResult(
        status,
        code,
        outputs.get("out", b"").decode("utf-8", errors="replace"),
        outputs.get("err", b"").decode("utf-8", errors="replace"),
        time.monotonic() - start,
        cpu_seconds=cpu,
    )


def _communicate(proc: subprocess.Popen[bytes], timeout: float, start: float) -> RunResult:
    """The run without ``os.wait4`` (no CPU time)."""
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
