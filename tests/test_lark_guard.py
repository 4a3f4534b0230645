"""The parser tunes Lark's internals (issue 12): only on Lark versions it was checked against,
with a plain fallback that gives the same results.  When a new Lark is installed, the first
test says exactly what changed."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import warnings
from pathlib import Path
from typing import Any

import pytest

import hddl
from hddl.parsing import core
from hddl.parsing import lark_build as lp

ROOT = Path(__file__).resolve().parent.parent
SAMPLES = sorted((ROOT / "examples").rglob("*.hddl")) + sorted((ROOT / "examples").rglob("*.pddl"))


def test_lark_internals_are_what_the_tuning_relies_on() -> None:
    lark, _ = core.build_parser(tune=False)
    version = lp.lark_version()
    problems = lp.tuning_problems(lark)
    if version in lp.TUNED_LARK:
        assert not problems, (
            f"Lark {version} is listed in hddl.parsing.lark_build.TUNED_LARK but its internals changed: "
            + "; ".join(problems)
        )
    elif problems:
        pytest.fail(
            f"Lark {version[0]}.{version[1]} changed what hddl.parsing.lark_build.tune relies on, so the "
            f"parser runs untuned (correct, slower): " + "; ".join(problems)
        )
    else:
        warnings.warn(
            f"Lark {version[0]}.{version[1]} is not in hddl.parsing.lark_build.TUNED_LARK, so the parser "
            "runs untuned; its internals look the same: add it there after the suite passes",
            stacklevel=1,
        )


def test_tuning_is_applied_only_where_it_was_checked(monkeypatch: pytest.MonkeyPatch) -> None:
    lark, _ = core.build_parser(tune=False)
    monkeypatch.setattr(lp, "TUNED_LARK", ((0, 1),))
    assert lp.tune(lark) is False
    monkeypatch.setattr(lp, "TUNED_LARK", (lp.lark_version(),))
    assert lp.tune(lark) is (not lp.tuning_problems(core.build_parser(tune=False)[0]))


def test_plain_parser_gives_the_same_results(monkeypatch: pytest.MonkeyPatch) -> None:
    """Every file under examples/, as written and with a syntax error: the same nodes and the
    same diagnostics from the tuned and the plain parser."""
    tuned_parser = core.parser()
    plain_parser = core.Parser.from_lark(*core.build_parser(tune=False))
    assert SAMPLES
    for path in SAMPLES:
        text = path.read_text(encoding="utf-8")
        broken = text.replace(":parameters", ":parameters )", 1)
        got = []
        for parser in (tuned_parser, plain_parser):
            monkeypatch.setattr(core, "_PARSER", parser)
            good, bad = hddl.load(text, filename=str(path)), hddl.load(broken, filename=str(path))
            got.append((good.node, [(d.code, d.message, d.span) for d in (*good.report, *bad.report)]))
        assert got[0] == got[1], path


# ------------------------------------------------------------------------------ the driver's tables
# The integer driver runs on tables read out of Lark's internals (hddl.parsing.tables); on a Lark
# where that fails, or one not in DRIVER_LARK, Lark's own parser runs instead.  The choice is
# made once per process, so each case runs in a fresh interpreter with a cache of its own.

from hddl.parsing import lark_fallback as lf  # noqa: E402
from hddl.parsing import tables as tb  # noqa: E402
from hddl.parsing.driver import Driver  # noqa: E402

ERRORS = sorted((ROOT / "tests" / "fixtures" / "parse" / "errors").glob("*.hddl"))
CONSTRUCTS = sorted((ROOT / "tests" / "fixtures" / "parse" / "constructs").glob("*.hddl"))

#: run in a fresh interpreter: argv[1] is the fault, the rest the files; prints the parser's
#: origin, its driver's class, the warnings and, per file as written and with a syntax error,
#: the node's repr (spans included) and every diagnostic
_PROBE = r'''
import json, sys, warnings
warnings.simplefilter("always")
fault, files = sys.argv[1], sys.argv[2:]
import hddl
from hddl.parsing import core, lark_build

if fault == "version":
    import lark
    lark.__version__ = "9.0.0"
elif fault in ("hidden", "shift"):
    build = lark_build.build_lark

    class Renamed:  # Lark's LALR parser with its inner parser (and its parse_table) renamed
        def __init__(self, inner):
            self._inner = inner
        def parse(self, *a, **k):
            return self._inner.parse(*a, **k)
        def parse_interactive(self, *a, **k):
            return self._inner.parse_interactive(*a, **k)

    def faulty(*a, **k):
        made, origin = build(*a, **k)
        if fault == "hidden":
            made.parser.parser = Renamed(made.parser.parser)
        else:  # the action class the table builder compares with is another object
            import lark.parsers.lalr_analysis as analysis
            analysis.Shift = type("Shift", (), {})
        return made, origin

    lark_build.build_lark = faulty
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    p = core.parser()
out = {"origin": p.origin, "driver": type(p.driver).__name__,
       "warnings": [(type(w.message).__name__, str(w.message)) for w in caught], "files": []}
for f in files:
    text = open(f, encoding="utf-8").read()
    for t in (text, text.replace(":parameters", ":parameters )", 1), text.replace("(:action", "(:action (", 1)):
        r = hddl.load(t, filename=f)
        out["files"].append([repr(r.node), [[d.code, d.message, repr(d.span), d.hint] for d in r.report]])
print(json.dumps(out))
'''


def _probe(fault: str, files: list[Path], cache: Path) -> dict[str, Any]:
    env = {k: v for k, v in os.environ.items() if k != "HDDL_NO_PARSER_CACHE"}
    env["XDG_CACHE_HOME"] = str(cache)
    done = subprocess.run([sys.executable, "-c", _PROBE, fault, *map(str, files)], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=300, check=False)
    assert done.returncode == 0, done.stderr
    got: dict[str, Any] = json.loads(done.stdout)
    return got


def _fault_files() -> list[Path]:
    files = [*SAMPLES[:4], *ERRORS, *CONSTRUCTS[:6]]
    corpora = os.environ.get("HDDL_CORPORA")
    if corpora:
        root = Path(corpora) if Path(corpora).is_absolute() else ROOT / corpora
        files += sorted(root.glob("ipc2020/*/*/domain.hddl"))[:2]
        depots = root / "ipc2020" / "total-order" / "Depots"
        files += [depots / "domain.hddl", depots / "p01.hddl"] if (depots / "p01.hddl").is_file() else []
    return files


@pytest.fixture(scope="module")
def normal_run(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    return _probe("none", _fault_files(), tmp_path_factory.mktemp("cache"))


@pytest.mark.parametrize("fault", ["version", "hidden", "shift"])
def test_a_lark_the_driver_cannot_run_on_falls_back_to_larks_parser(
        fault: str, normal_run: dict[str, Any], tmp_path: Path) -> None:
    """An unknown Lark version, Lark's inner parser (and its ``parse_table``) renamed, or the
    ``Shift`` the table builder compares with replaced: every file still parses, with Lark's own
    parser, to the same nodes (spans included) and the same diagnostics, with one warning that
    names the Lark version and what was missing; no tables are stored for that Lark."""
    assert normal_run["origin"] == "built" and normal_run["driver"] == "Driver"
    assert not [w for w in normal_run["warnings"] if w[0] == "LarkFallbackWarning"]
    got = _probe(fault, _fault_files(), tmp_path)
    assert got["origin"] == "lark-only" and got["driver"] == "LarkDriver"
    fallback = [m for kind, m in got["warnings"] if kind == "LarkFallbackWarning"]
    assert len(fallback) == 1, got["warnings"]
    import lark

    why = {"version": "9.0.0 is not a version the driver was checked against",
           "hidden": "AttributeError", "shift": "Tables.from_lark"}[fault]
    assert why in fallback[0] and ("9.0.0" if fault == "version" else lark.__version__) in fallback[0]
    assert len(got["files"]) == len(normal_run["files"])
    for n, (a, b) in enumerate(zip(normal_run["files"], got["files"], strict=True)):
        assert a == b, _fault_files()[n // 3]
    assert any(d for _, d in got["files"]) and any(not d for _, d in got["files"])
    assert not list((tmp_path / "hddl").glob("tables-*")), "tables stored for a Lark they were not checked on"


def test_the_driver_runs_on_the_installed_lark() -> None:
    """Fails when a new Lark changed what the integer driver relies on: the parser then runs
    on Lark's own parser (correct, slower) and this says why."""
    import lark

    lark_obj, builder = core.build_parser()
    tables, problem = lf.driver_tables(lark_obj, builder)
    assert tables is not None, (
        f"Lark {lark.__version__} changed what hddl's LALR driver relies on, so every process parses "
        f"with Lark's own parser (same results, slower): {problem}.  Check what "
        "hddl.parsing.tables.Tables.from_lark reads (lark.parser.parser.parser.parse_table: states, "
        "start_states, end_states; lark.parsers.lalr_analysis.Shift; Rule.origin.name, .expansion, "
        ".alias, .options.template_source; the callbacks), then add the version to "
        "hddl.parsing.lark_fallback.DRIVER_LARK"
    )
    p = core.parser()
    assert isinstance(p.driver, Driver) and p.tables is not None, (
        f"the process parser runs on {type(p.driver).__name__} (origin {p.origin!r}), not the integer driver"
    )


def test_the_self_check_catches_tables_that_parse_differently() -> None:
    lark_obj, builder = core.build_parser()
    tables = tb.Tables.from_lark(lark_obj, builder)
    assert lf._self_check(tables, lark_obj, builder) == ""
    # two rules' callbacks swapped: the tables still parse, to another result
    i, j = [n for n, r in enumerate(tables.rules) if r[4][0] == "f"][:2]
    a, b = tables.rules[i], tables.rules[j]
    tables.rules[i], tables.rules[j] = (*a[:4], b[4]), (*b[:4], a[4])
    assert lf._self_check(tables, lark_obj, builder) != ""


def test_the_tables_cache_key_holds_the_lark_version() -> None:
    import lark

    ident = tb.identity("grammar", ["x"])
    assert ident is not None and f"\nlark {lark.__version__} " in ident
    assert "lark_fallback.py" in tb._CODE  # DRIVER_LARK is part of the code the key is made from
