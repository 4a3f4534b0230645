"""The built wheel carries the grammar and a non-editable install of it parses."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

pytestmark = pytest.mark.slow


def _build_wheel(out: Path) -> Path:
    cmd = [sys.executable, "-m", "build", "--wheel", "--outdir", str(out)]
    if importlib.util.find_spec("hatchling") is not None:
        cmd.append("--no-isolation")  # the dev extra has hatchling: no download, seconds
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300, check=False)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    [wheel] = out.glob("*.whl")
    return wheel


def test_wheel_has_grammar_and_parses_when_installed(tmp_path: Path) -> None:
    if importlib.util.find_spec("build") is None:
        pytest.skip("the 'build' package (dev extra) is not installed")
    wheel = _build_wheel(tmp_path / "dist")
    with zipfile.ZipFile(wheel) as zf:
        names = zf.namelist()
        assert "hddl/grammars/hddl.lark" in names
        packaged = zf.read("hddl/grammars/hddl.lark").decode()
    assert packaged == (ROOT / "grammars" / "hddl.lark").read_text()

    target = tmp_path / "site"
    proc = subprocess.run(
        [sys.executable, "-m", "pip", "install", "--no-deps", "--no-index", "--quiet",
         "--target", str(target), str(wheel)],
        capture_output=True, text=True, timeout=600, check=False,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert (target / "hddl" / "grammars" / "hddl.lark").is_file()

    script = (
        "import hddl, hddl.parsing.core as c, pathlib, sys\n"
        "assert pathlib.Path(hddl.__file__).resolve().is_relative_to(pathlib.Path(sys.argv[1]).resolve()), hddl.__file__\n"
        "import importlib.resources as r\n"
        "assert r.files('hddl').joinpath('grammars/hddl.lark').is_file()\n"
        "d = hddl.parse_domain('(define (domain d) (:predicates (p ?x)) (:task t :parameters (?x))"
        " (:method m :parameters (?x) :task (t ?x) :subtasks (a ?x)) (:action a :parameters (?x)))')\n"
        "print(d.name, len(d.methods), len(d.actions))\n"
    )
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH",)}
    env["PYTHONPATH"] = str(target)
    run = subprocess.run(
        [sys.executable, "-c", script, str(target)],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600, check=False,
    )
    assert run.returncode == 0, run.stderr[-2000:]
    assert run.stdout.strip() == "d 1 1"
