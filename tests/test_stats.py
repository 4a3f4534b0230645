"""Statistics: descriptive tables, Mann–Whitney U checked against hand-computed values,
self-applicability and generality."""

from __future__ import annotations

import math
from itertools import combinations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vision2htn.stats import (
    METRICS,
    Observation,
    analyze,
    applicability,
    describe,
    factor_levels,
    mann_whitney,
    mark,
    mean_sd,
)


def _obs(domain: str = "bw", n_tasks: int = 1, *, success: dict[str, float | None] | None = None,
         **factors: str) -> Observation:
    return Observation(domain=domain, factors=factors, n_tasks=n_tasks, n_methods=2 * n_tasks,
                       success=success or {})


def _exact_two_sided(a: list[float], b: list[float]) -> tuple[float, float]:
    """U of ``a`` and the exact two-sided p-value by enumerating every rank assignment
    (no ties), written independently of scipy."""
    pooled = sorted(a + b)
    rank = {v: i + 1 for i, v in enumerate(pooled)}
    n1, n2 = len(a), len(b)
    u_obs = sum(rank[v] for v in a) - n1 * (n1 + 1) / 2
    us = [sum(c) - n1 * (n1 + 1) / 2 for c in combinations(range(1, n1 + n2 + 1), n1)]
    total = len(us)
    le = sum(u <= u_obs for u in us) / total
    ge = sum(u >= u_obs for u in us) / total
    return u_obs, min(1.0, 2 * min(le, ge))


def _samples(a: list[float], b: list[float]) -> list[Observation]:
    return ([_obs(success={"basic": v}, tasks="withTask") for v in a]
            + [_obs(success={"basic": v}, tasks="noTask") for v in b])


@pytest.mark.parametrize(
    ("a", "b", "u", "p"),
    [
        ([2.0, 3.0], [5.0, 6.0], 0.0, 1 / 3),  # 2 of C(4,2)=6 arrangements as extreme
        ([1.0, 2.0, 3.0], [4.0, 5.0], 0.0, 0.2),  # 2 of C(5,3)=10
        ([4.0, 5.0], [1.0, 2.0, 3.0], 6.0, 0.2),  # U of the first sample is n1*n2 - 0
        ([0.1, 0.4, 0.3], [0.2, 0.5], 2.0, 0.8),  # ranks 1,4,3 -> R=8, U=2; P(U<=2)=4/10
    ],
)
def test_mann_whitney_exact_small_samples(a: list[float], b: list[float], u: float,
                                          p: float) -> None:
    row = mann_whitney(_samples(a, b), "tasks", metrics=["success_basic"])[0]
    assert (row.level_a, row.level_b, row.n_a, row.n_b) == ("withTask", "noTask", len(a), len(b))
    assert row.u == pytest.approx(u)
    assert row.p == pytest.approx(p)


def test_mann_whitney_with_ties_uses_normal_approximation() -> None:
    # a=[1,2,2], b=[2,5]: midranks 1, 3, 3 | 3, 5 -> R_a = 7, U_a = 1; mu = 3;
    # var = n1*n2/12 * ((n+1) - sum(t^3-t)/(n(n-1))) = 0.5 * (6 - 24/20) = 2.4;
    # z = (|1-3| - 0.5)/sqrt(2.4) (continuity correction); p = erfc(z/sqrt 2)
    z = 1.5 / math.sqrt(2.4)
    expected = math.erfc(z / math.sqrt(2))
    row = mann_whitney(_samples([1, 2, 2], [2, 5]), "tasks", metrics=["success_basic"])[0]
    assert row.u == pytest.approx(1.0)
    assert row.p == pytest.approx(expected, rel=1e-9)
    assert expected == pytest.approx(0.33292, abs=1e-5)


@settings(max_examples=30, deadline=None)
@given(st.lists(st.integers(0, 1000), min_size=5, max_size=8, unique=True))
def test_mann_whitney_matches_enumeration(values: list[int]) -> None:
    k = len(values) // 2
    a = [float(v) for v in values[:k]]
    b = [float(v) for v in values[k:]]
    u, p = _exact_two_sided(a, b)
    row = mann_whitney(_samples(a, b), "tasks", metrics=["success_basic"])[0]
    assert row.u == pytest.approx(u)
    assert row.p == pytest.approx(p)


def test_identical_samples_and_empty_levels() -> None:
    rows = mann_whitney(_samples([1.0, 1.0], [1.0, 1.0]), "tasks", metrics=["success_basic"])
    assert rows[0].u == 2.0 and rows[0].p == pytest.approx(1.0) and rows[0].mark == ""
    # a level whose values are all unknown gives no test but keeps the sample sizes
    obs = [_obs(tasks="withTask", success={"basic": 1.0}), _obs(tasks="noTask",
                                                                success={"basic": None})]
    row = mann_whitney(obs, "tasks", metrics=["success_basic"])[0]
    assert (row.n_a, row.n_b, row.u, row.p, row.mark) == (1, 0, None, None, "")


def test_marks() -> None:
    assert [mark(p) for p in (0.0099, 0.01, 0.049, 0.05, 0.5, None, math.nan)] == [
        "**", "*", "*", "", "", "", ""]


def test_mean_sd_sample_deviation() -> None:
    assert mean_sd([]) == (None, None)
    assert mean_sd([4.0]) == (4.0, None)
    m, sd = mean_sd([2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0])
    assert m == 5.0
    assert sd == pytest.approx(math.sqrt(32 / 7))


def test_describe_per_domain_and_level() -> None:
    obs = [_obs("bw", 2, tasks="withTask"), _obs("bw", 4, tasks="withTask"),
           _obs("bw", 9, tasks="noTask"), _obs("oc", 1, tasks="noTask")]
    rows = {(r.domain, r.level, r.metric): r for r in describe(obs, "tasks", ["tasks", "methods"])}
    r = rows[("bw", "withTask", "tasks")]
    assert (r.n, r.mean, r.sd) == (2, 3.0, pytest.approx(math.sqrt(2)))
    assert rows[("bw", "withTask", "methods")].mean == 6.0
    assert rows[("bw", "noTask", "tasks")].sd is None  # one value: no sample sd
    # a level absent in a domain is listed with n = 0
    assert rows[("oc", "withTask", "tasks")].n == 0
    assert rows[("oc", "withTask", "tasks")].mean is None


def test_factor_levels_canonical_order() -> None:
    obs = [_obs(visual=v) for v in ("hard", "null", "basic", "intermediate")]
    assert factor_levels(obs, "visual") == ["null", "basic", "intermediate", "hard"]
    obs = [_obs(model=m) for m in ("openai", "claude", "gemini")]
    assert factor_levels(obs, "model") == ["claude", "gemini", "openai"]


def test_pairs_for_many_levels() -> None:
    obs = [_obs(visual=v, success={"basic": 0.5}) for v in ("null", "basic", "hard")]
    obs.append(_obs("oc", visual="intermediate", success={"basic": 0.5}))
    obs.append(_obs("oc", visual="null", success={"basic": 0.5}))
    pairs = [(r.domain, r.level_a, r.level_b)
             for r in mann_whitney(obs, "visual", ["success_basic"])]
    # only the levels each domain has
    assert pairs == [("bw", "null", "basic"), ("bw", "null", "hard"), ("bw", "basic", "hard"),
                     ("oc", "null", "intermediate")]


def test_applicability_self_and_generality() -> None:
    obs = [
        _obs(visual="basic", success={"basic": 1.0, "intermediate": 0.5, "hard": 0.0}),
        _obs(visual="basic", success={"basic": 0.5, "intermediate": 0.5, "hard": 0.5}),
        _obs(visual="hard", success={"basic": 1.0, "intermediate": 1.0, "hard": 0.25}),
        # a flawed-only set is unknown and left out of the mean of the others
        _obs(visual="hard", success={"basic": 0.0, "intermediate": None, "hard": 0.75}),
        _obs(visual="null", success={"basic": 1.0, "intermediate": 1.0, "hard": 1.0}),
    ]
    rows = {r.visual: r for r in applicability(obs)}
    assert set(rows) == {"basic", "hard", "all"}  # null has no own level
    b = rows["basic"]
    assert (b.n, b.self_mean, b.general_mean) == (2, 0.75, 0.375)
    assert b.self_sd == pytest.approx(math.sqrt(0.125))
    assert b.general_sd == pytest.approx(math.sqrt(2 * 0.125**2))
    h = rows["hard"]
    assert (h.self_mean, h.general_mean) == (0.5, 0.5)  # generality: mean(1.0, 0.0)
    assert rows["all"].n == 4
    assert rows["all"].self_mean == pytest.approx((1.0 + 0.5 + 0.25 + 0.75) / 4)


def test_analyze_grid() -> None:
    obs = []
    for i, (t, v) in enumerate([(t, v) for t in ("withTask", "noTask")
                                for v in ("null", "basic", "intermediate", "hard")]):
        for rep in range(3):
            obs.append(Observation(domain="bw", factors={"tasks": t, "visual": v, "model": "m",
                                                         "example": "noExample"},
                                   n_tasks=i + rep, n_methods=2 * i + rep, repetition=rep + 1,
                                   success={"basic": 0.1 * rep, "intermediate": 0.5,
                                            "hard": 0.0}))
    a = analyze(obs)
    assert a.observations == 24 and a.domains == ["bw"]
    assert a.factors["visual"] == ["null", "basic", "intermediate", "hard"]
    # tasks: 1 pair, visual: 6 pairs, model/example: 0 pairs (one level) — times 5 metrics
    assert len(a.tests) == (1 + 6) * len(METRICS)
    t = next(r for r in a.tests if r.factor == "tasks" and r.metric == "tasks")
    assert (t.n_a, t.n_b) == (12, 12)
    assert t.p is not None and t.p < 0.01 and t.mark == "**"


def test_unknown_metric() -> None:
    with pytest.raises(KeyError):
        _obs().value("speed")
