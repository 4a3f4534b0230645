"""Validator speed.

1. Parse and validate the generated domains of vision2htn/outputs-sample (about 10 KB each; the
   goal: at most 10 ms for both together per domain, since this runs in every repair round).
2. The IPC 2020 corpus: for every domain/problem pair (paired as in tests/test_validate_corpus.py)
   the time to parse both files and the time to validate the pair; the goal: validation adds at
   most 30% to the parse time.

Usage::

    HDDL_CORPORA=../shared/corpora python benchmarks/validate_corpus.py [--repeat 20] [--every 1]

Prints a Markdown table for docs/benchmarks.md.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import hddl  # noqa: E402
from hddl.parsing import load  # noqa: E402
from tests.test_validate_corpus import _pairs  # noqa: E402


def corpora() -> Path:
    value = os.environ.get("HDDL_CORPORA") or str(ROOT.parent / "shared" / "corpora")
    p = Path(value)
    if not p.is_absolute():
        p = (ROOT / p).resolve()
    if not p.is_dir():
        sys.exit(f"corpora not found at {p}: set HDDL_CORPORA")
    os.environ["HDDL_CORPORA"] = str(p)
    return p


def generated(root: Path, repeat: int) -> list[tuple[str, int, float, float]]:
    rows = []
    for f in sorted((root / "vision2htn" / "outputs-sample").glob("*.hddl")):
        text = f.read_text()
        load(text, kind="domain")  # warm the parser (grammar built once per process)
        parse_t, val_t = [], []
        for _ in range(repeat):
            t0 = time.perf_counter()
            node = load(text, kind="domain", filename=f.name).node
            t1 = time.perf_counter()
            hddl.validate(node)
            t2 = time.perf_counter()
            parse_t.append(t1 - t0)
            val_t.append(t2 - t1)
        rows.append((f.name, len(text), statistics.median(parse_t), statistics.median(val_t)))
    return rows


def corpus(root: Path, every: int) -> tuple[int, float, float, list[tuple[str, float, float]]]:
    pairs = _pairs()[::every]
    parse_total = val_total = 0.0
    worst: list[tuple[str, float, float]] = []
    global CORPUS_BYTES, CORPUS_CPU
    cpu0 = time.process_time()
    for d, p in pairs:
        CORPUS_BYTES += (root / d).stat().st_size + ((root / p).stat().st_size if p else 0)
        t0 = time.perf_counter()
        dom = load(root / d, kind="domain").node
        prob = load(root / p, kind="problem").node if p else None
        t1 = time.perf_counter()
        report = hddl.validate(dom, prob)
        t2 = time.perf_counter()
        if not report.ok:
            print(f"unexpected error in {p or d}:\n{report.to_text()}", file=sys.stderr)
        parse_total += t1 - t0
        val_total += t2 - t1
        worst.append((p or d, t1 - t0, t2 - t1))
    CORPUS_CPU = time.process_time() - cpu0
    worst.sort(key=lambda x: -x[2])
    return len(pairs), parse_total, val_total, worst[:5]


#: bytes read (domain + problem of every pair) and CPU seconds of the corpus loop
CORPUS_BYTES = 0
CORPUS_CPU = 0.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=20)
    ap.add_argument("--every", type=int, default=1, help="take every N-th corpus pair")
    args = ap.parse_args()
    root = corpora()
    print("| generated domain | size | parse (median) | validate (median) | total |")
    print("| --- | ---: | ---: | ---: | ---: |")
    for name, size, pt, vt in generated(root, args.repeat):
        print(f"| {name} | {size / 1024:.1f} KB | {pt * 1e3:.1f} ms | {vt * 1e3:.1f} ms | {(pt + vt) * 1e3:.1f} ms |")
    n, pt, vt, worst = corpus(root, args.every)
    print()
    print(f"IPC 2020: {n} pairs, parse {pt:.1f} s, validate {vt:.1f} s, validation/parse = {vt / pt:.0%}")
    mb = CORPUS_BYTES / 1e6
    print(f"  as hddl check (parse + validate): {mb:.1f} MB in {pt + vt:.1f} s wall = {mb / (pt + vt):.2f} MB/s, "
          f"{CORPUS_CPU:.1f} s CPU = {mb / CORPUS_CPU:.2f} MB/s (load average {os.getloadavg()[0]:.1f})")
    for name, p, v in worst:
        print(f"  slowest validation: {name}: parse {p:.2f} s, validate {v:.2f} s")


if __name__ == "__main__":
    main()
