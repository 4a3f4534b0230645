"""benchmarks/startup_ab.py on one plan problem and one round: every row run from both trees (the
"before" tree here is a copy of this checkout's package), the JSON it writes, the table.  The
figures themselves are not checked: speed belongs in the benchmark."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

from tests.conftest import require_corpora

ROOT = Path(__file__).resolve().parents[1]
BENCH = ROOT / "benchmarks" / "startup_ab.py"


def test_one_round_from_both_trees(tmp_path: Path) -> None:
    root = require_corpora()
    before = tmp_path / "before"
    shutil.copytree(ROOT / "hddl", before / "hddl", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copytree(ROOT / "grammars", before / "grammars")
    out = tmp_path / "ab.json"
    proc = subprocess.run(
        [sys.executable, str(BENCH), str(before), "--rounds", "1", "--only", "total-order/Transport/pfile01",
         "--out", str(out)],
        capture_output=True, text=True, timeout=600, check=False,
        env={**os.environ, "HDDL_CORPORA": str(root)},
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    doc = json.loads(out.read_text(encoding="utf-8"))
    names = [r["name"] for r in doc["rows"]]
    assert names == ["python -c pass", "import hddl", "hddl --help",
                     "hddl check partial-order/Rover/domain.hddl",
                     "hddl check partial-order/Rover/domain.hddl (-S)",
                     "hddl plan total-order/Transport/pfile01.hddl"]
    for r in doc["rows"]:
        assert r["error"] == ""
        for which in ("before", "after"):
            [(wall, cpu)] = r[which]
            assert wall > 0 and cpu > 0
    assert "| `hddl --help` |" in proc.stdout and "`hddl plan` — before: median over the 1 problems" in proc.stdout


def test_a_tree_without_the_package_is_a_usage_error(tmp_path: Path) -> None:
    proc = subprocess.run([sys.executable, str(BENCH), str(tmp_path)], capture_output=True, text=True,
                          timeout=60, check=False)
    assert proc.returncode == 2 and "holds no package 'hddl'" in proc.stderr
