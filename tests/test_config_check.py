"""Configs fail at ``--check``, not at run time, with the line of the key (issue 13, item 7)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from vision2htn.cli import main
from vision2htn.config import ConfigError, load_config, toml_key_lines

ROOT = Path(__file__).resolve().parent.parent
BW = ROOT / "examples" / "blocksworld"


def _docs_example() -> str:
    """The experiment configuration of docs/evaluation.md, as written there."""
    doc = (ROOT / "docs" / "evaluation.md").read_text()
    section = doc.split("## Experiments", 1)[1]
    m = re.search(r"```toml\n(.*?)```", section, re.S)
    assert m is not None
    return m.group(1)


def _local_example(text: str, tmp_path: Path) -> Path:
    """The docs' example pointed at this repository's Blocksworld example and its demos."""
    text = text.replace("planning_files/blocksworld/blocksworld_domain.pddl", str(BW / "domain.pddl"))
    text = text.replace("planning_files/blocksworld/blocksworld_predefined_tasks.pddl", str(BW / "tasks.pddl"))
    text = text.replace("planning_files/blocksworld/pddl_problems", str(BW / "problems"))
    for level in ("basic", "intermediate", "hard"):
        text = text.replace(f"demos/bw/{level}", str(BW / "demos" / level))
    p = tmp_path / "study.toml"
    p.write_text(text)
    return p


def _line(text: str, needle: str) -> int:
    return next(i for i, line in enumerate(text.splitlines(), 1) if line.startswith(needle))


def test_uncommenting_the_docs_cache_lines_gives_a_valid_config(tmp_path: Path) -> None:
    text = _docs_example()
    assert "# cache_mode" in text
    text = text.replace('# cache_mode = "read-write"', 'cache_mode = "replay"')
    text = text.replace('# cache = "cache.sqlite"', 'cache = "cache.sqlite"')
    cfg = load_config(_local_example(text, tmp_path))
    assert cfg.cache_mode == "replay" and cfg.cache == tmp_path / "cache.sqlite"
    assert cfg.check_inputs() == []  # replay needs no key


def test_cache_mode_under_learn_fails_at_load_with_its_line(tmp_path: Path) -> None:
    text = _docs_example().replace("max_repairs = 5", 'max_repairs = 5\ncache_mode = "read-write"')
    path = _local_example(text, tmp_path)
    with pytest.raises(ConfigError) as info:
        load_config(path)
    msg = str(info.value)
    line = _line(text, 'cache_mode = "read-write"')
    assert f"{path}:{line}: learn.cache_mode: " in msg and "top level" in msg
    assert main(["experiment", str(path), "--check"]) == 2


def test_a_typo_in_learn_fails_with_a_hint_and_its_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    text = _docs_example().replace("max_repairs = 5", "max_repair = 3")
    path = _local_example(text, tmp_path)
    assert main(["experiment", str(path), "--check"]) == 2
    err = capsys.readouterr().err
    assert f"{path}:{_line(text, 'max_repair = 3')}: learn.max_repair: " in err
    assert "did you mean 'max_repairs'?" in err


@pytest.mark.parametrize(
    ("old", "new", "loc"),
    [
        ('planner = "embedded"', 'planer = "embedded"', "evaluation.planer"),
        ("cells = 4", "cels = 4", "concurrency.cels"),
        ('name = "blocksworld"', 'name = "blocksworld"\ndemo = "x"', "domains.0.demo"),
        ('shots = ["one-shot", "few-shot"]', 'shots = ["one-shot", "few-shot"]\nrepeats = 2', "factors.repeats"),
    ],
)
def test_unknown_keys_in_every_table_fail_with_their_line(tmp_path: Path, old: str, new: str, loc: str) -> None:
    text = _docs_example().replace(old, new)
    path = _local_example(text, tmp_path)
    with pytest.raises(ConfigError) as info:
        load_config(path)
    key = new.splitlines()[-1]
    assert f"{path}:{_line(text, key)}: {loc}: unknown key" in str(info.value)


def test_the_old_replay_only_spelling_is_read_as_replay(tmp_path: Path) -> None:
    text = _docs_example().replace('# cache_mode = "read-write"', 'cache_mode = "replay-only"')
    assert load_config(_local_example(text, tmp_path)).cache_mode == "replay"
    bad = _docs_example().replace('# cache_mode = "read-write"', 'cache_mode = "sometimes"')
    with pytest.raises(ConfigError, match=r"cache_mode"):
        load_config(_local_example(bad, tmp_path))


def test_learn_options_reach_learn(tmp_path: Path) -> None:
    text = _docs_example().replace(
        "max_repairs = 5", "max_repairs = 2\ntimeout = 30\nrun_timeout = 300\nmax_reply_bytes = 2000000\n"
        "semantic_max_nodes = 100000")
    cfg = load_config(_local_example(text, tmp_path))
    assert cfg.learn.kwargs() == {"max_repairs": 2, "timeout": 30.0, "run_timeout": 300.0,
                                  "max_reply_bytes": 2_000_000, "semantic_max_nodes": 100_000}
    bad = _docs_example().replace("max_repairs = 5", "semantic_max_nodes = 0")
    with pytest.raises(ConfigError, match=r"semantic_max_nodes"):
        load_config(_local_example(bad, tmp_path))
    bad = _docs_example().replace("max_repairs = 5", 'backends = ["native", "pandda"]')
    with pytest.raises(ConfigError, match=r"unknown validation backend"):
        load_config(_local_example(bad, tmp_path))


def test_check_rejects_what_the_run_would(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    for var in ("OPENAI_API_KEY", "GEMINI_API_KEY", "ANTHROPIC_API_KEY"):
        monkeypatch.delenv(var, raising=False)
    empty = tmp_path / "empty-demos"
    empty.mkdir()
    text = _docs_example().replace('hard = "demos/bw/hard"', f'hard = "{empty}"')
    text = text.replace('models = ["openai:gpt-5.4"', 'models = ["openia:gpt-5.4", "openai:gpt-5.4"')
    path = _local_example(text, tmp_path)
    assert main(["experiment", str(path), "--check"]) == 1
    err = capsys.readouterr().err
    models_line = _line(text, "models = [")
    assert f"{path}:{models_line}: unknown model spec 'openia:gpt-5.4'" in err
    assert f"{path}:{models_line}: openai:gpt-5.4: OPENAI_API_KEY is not set" in err
    assert "GEMINI_API_KEY is not set" in err and "ANTHROPIC_API_KEY is not set" in err
    assert f"{path}:{_line(text, 'demos = {')}: domain blocksworld, visual level hard: " in err
    assert "no demonstration in this folder" in err

    monkeypatch.setenv("OPENAI_API_KEY", "sk-with a space")
    assert main(["experiment", str(path), "--check"]) == 1
    err = capsys.readouterr().err
    assert "OPENAI_API_KEY holds a character" in err and "with a space" not in err


def test_a_malformed_base_url_in_a_spec_fails_at_load(tmp_path: Path) -> None:
    text = _docs_example().replace('models = ["openai:gpt-5.4"', 'models = ["local:m@http://[::1"')
    with pytest.raises(ConfigError, match=r"not a valid URL"):
        load_config(_local_example(text, tmp_path))


def test_toml_key_lines_follow_tables_arrays_and_inline_tables() -> None:
    text = '\n'.join([
        'name = "x"',                        # 1
        'models = [',                        # 2
        '  "a", "b [c]",',                    # 3
        ']',                                 # 4
        '[[domains]]',                       # 5
        'name = "one"',                      # 6
        'demos = { basic = "d1", hard = "d2" }',  # 7
        '[[domains]]',                       # 8
        '"name" = "two"',                    # 9
        'text = """',                        # 10
        'fake = 1',                          # 11
        '"""',                               # 12
        '[learn]',                           # 13
        'max_repair = 3   # typo',           # 14
        'evaluation.timeout = 5',            # 15
    ])
    lines = toml_key_lines(text)
    assert lines[("models",)] == 2 and lines[("domains", 0)] == 5 and lines[("domains", 1, "name")] == 9
    assert lines[("domains", 0, "demos", "hard")] == 7
    assert ("domains", 1, "fake") not in lines
    assert lines[("learn", "max_repair")] == 14 and lines[("learn", "evaluation", "timeout")] == 15
