"""Experiment configuration: TOML loading, validation messages, the grid of cells."""

from __future__ import annotations

from pathlib import Path

import pytest

from vision2htn.config import (
    ConfigError,
    ExperimentConfig,
    load_config,
    model_label,
    normalize_example,
    normalize_visual,
)

STUDY = """
name = "study"
repetitions = 3

[factors]
tasks = [true, false]
visual = ["none", "basic", "intermediate", "hard"]
models = ["openai:gpt-5.4", "gemini:gemini-2.5-pro", { spec = "anthropic:claude-opus-4-1", label = "claude" }]
shots = ["one-shot", "few-shot"]

[[domains]]
name = "blocksworld"
domain = "bw/domain.pddl"
tasks = "bw/tasks.pddl"
problems = "bw/pddl_problems"
demos = { basic = "demos/basic.mp4", intermediate = ["demos/i1", "demos/i2"], hard = "demos/hard" }

[concurrency]
cells = 2
model_calls = 3

[evaluation]
timeout = 30
"""


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "exp.toml"
    p.write_text(text, encoding="utf-8")
    return p


def test_study_grid_has_48_configurations_times_3(tmp_path: Path) -> None:
    cfg = load_config(_write(tmp_path, STUDY))
    cells = cfg.cells()
    assert len(cells) == 2 * 4 * 3 * 2 * 3
    assert len({c.id for c in cells}) == len(cells)
    assert cells[0].id == "blocksworld_null_openai-gpt-5.4_withTask_noExample_r1"
    assert {c.model for c in cells} == {"openai-gpt-5.4", "gemini-gemini-2.5-pro", "claude"}
    assert cfg.concurrency.cells == 2 and cfg.concurrency.model_calls == 3
    assert cfg.concurrency.planning == 1
    assert cfg.evaluation.timeout == 30 and cfg.evaluation.planner == "embedded"


def test_paths_resolved_from_the_config_folder(tmp_path: Path) -> None:
    cfg = load_config(_write(tmp_path, STUDY))
    d = cfg.domains[0]
    assert d.domain == tmp_path / "bw/domain.pddl"
    assert d.problems == tmp_path / "bw/pddl_problems"
    assert d.demo_paths("intermediate") == [tmp_path / "demos/i1", tmp_path / "demos/i2"]
    assert d.demo_paths("null") == []
    issues = cfg.check_inputs()
    assert any("domain file not found" in i for i in issues)
    assert any("demos not found" in i and "basic.mp4" in i for i in issues)


def test_digest_ignores_concurrency(tmp_path: Path) -> None:
    a = load_config(_write(tmp_path, STUDY))
    b = load_config(_write(tmp_path, STUDY.replace("cells = 2", "cells = 7")))
    c = load_config(_write(tmp_path, STUDY.replace("repetitions = 3", "repetitions = 2")))
    assert a.digest() == b.digest() != c.digest()


def test_toml_syntax_error_names_file_and_line(tmp_path: Path) -> None:
    with pytest.raises(ConfigError) as e:
        load_config(_write(tmp_path, "name = \"x\"\n[factors\n"))
    assert "exp.toml" in str(e.value) and "line 2" in str(e.value)


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (("visual = [\"none\"", "visual = [\"blurry\""), "unknown visual level 'blurry'"),
        (("repetitions = 3", "repetitions = 0"), "repetitions"),
        (("shots = [\"one-shot\", \"few-shot\"]", "shots = [\"one-shot\", \"one-shot\"]"),
         "duplicate levels"),
        (("name = \"blocksworld\"", "name = \"blocks_world\""), "without '_'"),
        (("timeout = 30", "timeout = 30\nspeed = 2"), "evaluation.speed"),
        (("label = \"claude\"", "label = \"my_model\""), "must not contain '_'"),
    ],
)
def test_validation_errors_name_the_field(tmp_path: Path, edit: tuple[str, str],
                                          message: str) -> None:
    with pytest.raises(ConfigError) as e:
        load_config(_write(tmp_path, STUDY.replace(*edit)))
    assert message in str(e.value)
    assert str(tmp_path / "exp.toml") in str(e.value)


def test_missing_file() -> None:
    with pytest.raises(ConfigError, match="cannot read"):
        load_config("/nonexistent/exp.toml")


def test_level_aliases() -> None:
    assert normalize_visual("NONE") == "null"
    assert normalize_example("zero-shot") == "noExample"
    assert normalize_example(True) == "withExample"
    assert model_label("htn-maker") == "htn-maker"
    assert "_" not in model_label("local:my_model@http://x")


def test_example_and_shots_are_exclusive() -> None:
    with pytest.raises(ValueError, match="either 'shots' or 'example'"):
        ExperimentConfig.model_validate({
            "domains": [{"name": "d", "domain": "d.pddl", "problems": "p"}],
            "factors": {"models": ["m"], "shots": ["one-shot"], "example": ["noExample"]}})
