"""benchmarks/startup.py on one plan problem and one run per command: every row measured, the
JSON it writes, the goals table, and PANDA's chain column (a number where the chain is on PATH,
else "not available").  The figures themselves are not checked: speed belongs in the benchmark."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

from tests.conftest import require_corpora

BENCH = Path(__file__).resolve().parents[1] / "benchmarks" / "startup.py"


def test_one_run_of_every_row_and_one_plan_problem(tmp_path: Path) -> None:
    root = require_corpora()
    out = tmp_path / "startup.json"
    proc = subprocess.run(
        [sys.executable, str(BENCH), "--repeat", "1", "--only", "total-order/Transport/pfile01",
         "--out", str(out)],
        capture_output=True, text=True, timeout=600, check=False,
        env={**os.environ, "HDDL_CORPORA": str(root)},
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    doc = json.loads(out.read_text(encoding="utf-8"))
    names = [r["name"] for r in doc["rows"]]
    assert names[:9] == ["python -c pass", "python -S -c pass", "import hddl", "import hddl (-S)",
                         "import hddl.ast", "hddl --help", "hddl --help (-S)", "vision2htn --help",
                         "lark_parser()"]
    assert names[9].startswith("hddl check partial-order/Rover/domain.hddl")
    assert names[10] == names[9] + " (-S)" and names[11] == "parser()"
    for r in doc["rows"]:
        assert r["error"] == "" and len(r["times"]) == 1 and r["median"] > 0
        assert len(r["cpu"]) == 1 and r["cpu_median"] > 0
    # the in-process timers: the import and the parser's construction, inside their processes
    by = {r["name"]: r for r in doc["rows"]}
    assert 0 < by["import hddl"]["inner_median"] < by["import hddl"]["median"]
    assert 0 < by["lark_parser()"]["inner_median"] < by["lark_parser()"]["median"]
    assert 0 < by["parser()"]["inner_median"] < by["parser()"]["median"]
    [plan] = doc["plans"]
    assert plan["problem"] == "total-order/Transport/pfile01.hddl"
    assert plan["hddl"]["error"] == "" and plan["hddl"]["returncodes"] == [0]
    chain = all(shutil.which(t) for t in ("pandaPIparser", "pandaPIgrounder", "pandaPIengine"))
    if chain:
        assert plan["panda"]["status"] == "solved" and plan["ratio"] is not None
    else:
        assert plan["panda"] == {"status": "not available", "times": [], "median": None}
        assert "not available (PANDA's grounder and engine are not on PATH)" in proc.stdout
    assert "| `hddl --help` ≤ 0.1 s |" in proc.stdout
    assert "| `hddl check` on 10 KB ≤ 0.25 s, without site (-S) |" in proc.stdout
    assert "`hddl plan` median over the 1 problems ≤ 0.3 s" in proc.stdout
