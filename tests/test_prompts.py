"""Prompt templates: shipped as package files, rendered with the domain, tasks, example, frames."""

from __future__ import annotations

from pathlib import Path

import pytest

import hddl
from vision2htn.cli import main
from vision2htn.prompts import (
    TEMPLATES,
    FramePart,
    frame_caption,
    induction_prompt,
    load_example,
    repair_prompt,
    template,
)

ROOT = Path(__file__).resolve().parent.parent
BW = ROOT / "examples" / "blocksworld"
PDDL = (BW / "domain.pddl").read_text()
TASKS = (BW / "tasks.pddl").read_text()


@pytest.mark.parametrize("name", list(TEMPLATES))
def test_every_template_is_a_package_file(name: str) -> None:
    assert template(name).strip()
    assert (ROOT / "vision2htn" / "prompts" / "templates" / f"{name}.txt").is_file()


def test_unknown_template() -> None:
    with pytest.raises(KeyError, match="known are"):
        template("nope")


def test_induction_prompt_asks_for_what_the_study_needs() -> None:
    frames = tuple(FramePart(frame_caption(1, "demo.mp4", i, 3, i * 0.5), b"\xff\xd8jpeg") for i in (1, 2, 3))
    p = induction_prompt(
        PDDL, domain_name="blocksworld", frames=frames, visual_kind="videos", demo_count=1,
        tasks=TASKS, example=load_example("search_and_rescue"),
    )
    t = p.text.lower()
    for phrase in (
        "lifted",  # general structure, not the demonstrated instances
        "root task",  # root tasks for the general objectives
        "other objects, other initial states and other goals",  # methods that generalise
        "coordinate",  # multi-agent coordination where allowed
        "new predicate only when",  # new lifted predicates only when missing
        "valid hddl only",
        "supported",
        "generalisation",  # per-construct comment: evidence or generalisation
        "no markdown",
    ):
        assert phrase in t, phrase
    assert '"blocksworld"' in p.text and "(:action stack" in p.text
    assert "make-on-table" in p.text  # the annotated tasks
    assert "search and rescue" in p.text and "m-rescue-carry" in p.text  # the example
    assert "3 frames" in p.text and "demonstration video " in p.text
    assert "$" not in p.text + p.tail  # every placeholder filled
    parts = p.parts()
    assert len(parts) == 1 + 2 * 3 + 1
    assert p.to_request(seed=1).image_count == 3
    assert "Markdown" in p.system


def test_induction_without_visual_input_tasks_or_example() -> None:
    p = induction_prompt(PDDL, domain_name="blocksworld")
    assert "No demonstrations are available" in p.text
    assert "No compound tasks are given" in p.text
    assert "For illustration only" not in p.text
    assert p.frames == () and p.to_request().image_count == 0


def test_repair_prompt() -> None:
    p = repair_prompt(
        domain_name="blocksworld", pddl_domain=PDDL, domain_text="(define (domain blocksworld))",
        errors="In method m:\n- error H115: line 3: subtask 'grab' is neither a declared task nor an action",
    )
    assert "H115" in p.text and "Keep the hierarchy" in p.text and "(define (domain blocksworld))" in p.text
    assert "(:action pickup" in p.text
    t = repair_prompt(domain_name="d", pddl_domain=PDDL, domain_text="...", truncated=True, no_hddl=True, errors="none found.")
    assert "cut off" in t.text and "No HDDL domain could be found" in t.text and "none found." in t.text


def test_prompt_digest_depends_on_frames() -> None:
    a = induction_prompt(PDDL, domain_name="b", frames=(FramePart("c", b"1"),))
    b = induction_prompt(PDDL, domain_name="b", frames=(FramePart("c", b"2"),))
    assert a.digest() != b.digest() and a.digest() == induction_prompt(PDDL, domain_name="b", frames=(FramePart("c", b"1"),)).digest()


def test_shipped_example_is_valid_hddl() -> None:
    ex = load_example("search-and-rescue")
    from vision2htn.learning import validate_domain

    report = validate_domain(ex.hddl, against=hddl.parse_domain(ex.pddl))
    assert report.ok, report.to_text()
    assert hddl.parse_domain(ex.hddl).name == "search-and-rescue"


def test_example_from_a_file(tmp_path: Path) -> None:
    (tmp_path / "mine.hddl").write_text("(define (domain mine))")
    (tmp_path / "mine.pddl").write_text("(define (domain mine-pddl))")
    ex = load_example(tmp_path / "mine.hddl")
    assert ex.name == "mine" and "mine-pddl" in ex.pddl
    with pytest.raises(FileNotFoundError, match="neither a shipped example"):
        load_example("nonexistent-example")


def test_cli_prompts_list_and_show(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["prompts", "list"]) == 0
    assert "repair" in capsys.readouterr().out
    assert main(["prompts", "show", "repair"]) == 0
    assert "$domain_text" in capsys.readouterr().out
    assert main(["prompts", "show"]) == 0
    out = capsys.readouterr().out
    assert out.count("=====") == 2 * len(TEMPLATES)
    assert main(["prompts", "show", "nope"]) == 2
    assert "unknown template" in capsys.readouterr().err


def test_cli_prompts_render_induction(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["prompts", "show", "induction", "--domain", str(BW / "domain.pddl"), "--tasks", str(BW / "tasks.pddl"), "--example", "search_and_rescue"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("[system]") and "make-on-table" in out and "$" not in out
    assert main(["prompts", "show", "induction", "--domain", "/no/such/file.pddl"]) == 2


def test_default_example_alias() -> None:
    from vision2htn.learning import DEFAULT_EXAMPLE

    assert load_example("default") == load_example(DEFAULT_EXAMPLE)
