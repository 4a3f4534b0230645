"""Shared test helpers: where the corpora are, and how to skip without them."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import HealthCheck
from hypothesis import settings as hypothesis_settings

# No test verdict may depend on the machine's speed or load (two copies of the suite on two
# cores included): hypothesis's 200 ms deadline per example and its "too slow" health check are
# wall clocks, so the suite runs without them (a test's own @settings adds to this profile).
hypothesis_settings.register_profile(
    "suite", deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
hypothesis_settings.load_profile("suite")

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"


def corpora_root() -> Path | None:
    """The shared corpora folder from HDDL_CORPORA (relative paths are taken from the repo root)."""
    value = os.environ.get("HDDL_CORPORA")
    if not value:
        return None
    p = Path(value)
    if not p.is_absolute():
        p = (ROOT / p).resolve()
    return p if p.is_dir() else None


def require_corpora() -> Path:
    """The corpora root, or skip (or fail, with HDDL_REQUIRE_CORPORA=1) with a clear reason."""
    root = corpora_root()
    if root is None:
        reason = (
            "needs the shared corpora: set HDDL_CORPORA to the folder holding ipc2020/ and "
            f"vision2htn/ (got {os.environ.get('HDDL_CORPORA')!r})"
        )
        if os.environ.get("HDDL_REQUIRE_CORPORA") == "1":
            pytest.fail(reason)
        pytest.skip(reason)
    return root


@pytest.fixture
def corpora() -> Path:
    return require_corpora()


def _need(reason: str) -> None:
    """Skip with the reason, or fail with it in CI (HDDL_REQUIRE_CORPORA=1)."""
    if os.environ.get("HDDL_REQUIRE_CORPORA") == "1":
        pytest.fail(reason)
    pytest.skip(reason)


def transcripts_root() -> Path | None:
    """``$HDDL_CORPORA/../backends/transcripts``: the recorded runs of the real HTN tools."""
    root = corpora_root()
    if root is None:
        return None
    p = (root.parent / "backends" / "transcripts").resolve()
    return p if p.is_dir() else None


def require_transcripts() -> Path:
    root = transcripts_root()
    if root is None:
        _need(
            "needs the recorded tool runs in $HDDL_CORPORA/../backends/transcripts "
            f"(HDDL_CORPORA={os.environ.get('HDDL_CORPORA')!r})"
        )
    assert root is not None
    return root


def live_panda_parser() -> str:
    """The real pandaPIparser (HDDL_PANDA_PARSER or PATH; CI puts ../shared/backends/panda on
    PATH), or skip (fail in CI) with the reason."""
    import shutil

    value = os.environ.get("HDDL_PANDA_PARSER") or shutil.which("pandaPIparser")
    if not value:
        _need(
            "the real pandaPIparser is not installed: put ../shared/backends/panda on PATH or set "
            "HDDL_PANDA_PARSER (.ci/run does)"
        )
    assert value is not None
    return value
