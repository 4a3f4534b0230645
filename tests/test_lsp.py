"""``hddl lsp``: a real LSP session over pipes with pygls's client (JSON-RPC framing), against
the server started as a subprocess: initialize, didOpen, publishDiagnostics, didChange (debounced),
hover, definition, references, outline, formatting, completion, a problem checked against its
domain, shutdown and exit.  Every wait has a time limit."""

from __future__ import annotations

import asyncio
import contextlib
import shutil
import sys
from collections.abc import AsyncIterator, Awaitable, Callable
from pathlib import Path

import pytest

pytest.importorskip("pygls", reason="the language server needs the [lsp] extra (pygls)")

from lsprotocol import types as T
from pygls.lsp.client import LanguageClient

FIX = Path(__file__).parent / "fixtures" / "view"
LIMIT = 15.0  # seconds any single answer may take (a hung server fails, never blocks)


class Session:
    def __init__(self, client: LanguageClient) -> None:
        self.client = client
        self.diagnostics: dict[str, list[T.PublishDiagnosticsParams]] = {}
        self.event = asyncio.Event()

    async def wait_diagnostics(self, uri: str, count: int) -> T.PublishDiagnosticsParams:
        async def until() -> T.PublishDiagnosticsParams:
            while len(self.diagnostics.get(uri, [])) < count:
                self.event.clear()
                await self.event.wait()
            return self.diagnostics[uri][count - 1]

        return await asyncio.wait_for(until(), LIMIT)

    def open(self, path: Path, text: str | None = None) -> str:
        uri = path.as_uri()
        self.client.text_document_did_open(T.DidOpenTextDocumentParams(T.TextDocumentItem(
            uri=uri, language_id="hddl", version=1,
            text=path.read_text() if text is None else text)))
        return uri


@contextlib.asynccontextmanager
async def session_of(tmp_path: Path, options: dict[str, object] | None = None
                     ) -> AsyncIterator[Session]:
    client = LanguageClient("hddl-test", "1")
    s = Session(client)

    @client.feature(T.TEXT_DOCUMENT_PUBLISH_DIAGNOSTICS)
    def on_diagnostics(params: T.PublishDiagnosticsParams) -> None:
        s.diagnostics.setdefault(params.uri, []).append(params)
        s.event.set()

    @client.feature(T.WINDOW_SHOW_MESSAGE)
    def on_message(params: T.ShowMessageParams) -> None:
        pass

    await client.start_io(sys.executable, "-m", "hddl", "lsp")
    await asyncio.wait_for(client.initialize_async(T.InitializeParams(
        capabilities=T.ClientCapabilities(), root_uri=tmp_path.as_uri(),
        initialization_options={"debounce": 0.05, **(options or {})})), LIMIT)
    client.initialized(T.InitializedParams())
    try:
        yield s
    finally:
        # shutdown and exit even after a failure, so the server process always ends
        await asyncio.wait_for(client.shutdown_async(None), LIMIT)
        client.exit(None)
        await asyncio.wait_for(client.stop(), LIMIT)


def run_session(tmp_path: Path, body: Callable[[Session], Awaitable[None]],
                options: dict[str, object] | None = None) -> None:
    async def main() -> None:
        async with session_of(tmp_path, options) as s:
            await body(s)

    asyncio.run(main())


def _pos(text: str, needle: str, nth: int = 0, inner: int = 1) -> T.Position:
    """The position `inner` characters into the `nth` occurrence of `needle`."""
    at = -1
    for _ in range(nth + 1):
        at = text.index(needle, at + 1)
    at += inner
    line = text.count("\n", 0, at)
    return T.Position(line=line, character=at - (text.rfind("\n", 0, at) + 1))


@pytest.fixture
def files(tmp_path: Path) -> tuple[Path, Path]:
    d = tmp_path / "domain.hddl"
    p = tmp_path / "p01.hddl"
    shutil.copy(FIX / "flawed-domain.hddl", d)
    shutil.copy(FIX / "flawed-problem.hddl", p)
    return d, p


def test_session(tmp_path: Path, files: tuple[Path, Path]) -> None:
    run_session(tmp_path, lambda s: _session(s, files))


async def _session(session: Session, files: tuple[Path, Path]) -> None:
    client = session.client
    dpath, ppath = files
    text = dpath.read_text()
    uri = session.open(dpath)
    first = await session.wait_diagnostics(uri, 1)
    codes = sorted(str(d.code) for d in first.diagnostics)
    assert "H603" in codes and "H601" in codes
    h603 = next(d for d in first.diagnostics if d.code == "H603")
    # at the task's name on line 8 (0-based 7), not the whole declaration
    assert (h603.range.start.line, h603.range.start.character) == (7, 9)
    assert h603.range.end.character == 9 + len("stuck")
    assert h603.severity == T.DiagnosticSeverity.Error and h603.source == "hddl"

    # typing: a change that adds an undeclared predicate; the debounced check reports it
    broken = text.replace("(:action finish :parameters ()\n    :precondition ()",
                          "(:action finish :parameters ()\n    :precondition (ready)")
    assert broken != text
    client.text_document_did_change(T.DidChangeTextDocumentParams(
        text_document=T.VersionedTextDocumentIdentifier(uri=uri, version=2),
        content_changes=[T.TextDocumentContentChangeWholeDocument(text=broken)]))
    second = await session.wait_diagnostics(uri, 2)
    assert second.version == 2
    assert any(d.code == "H114" and "ready" in d.message for d in second.diagnostics)
    client.text_document_did_change(T.DidChangeTextDocumentParams(
        text_document=T.VersionedTextDocumentIdentifier(uri=uri, version=3),
        content_changes=[T.TextDocumentContentChangeWholeDocument(text=text)]))
    third = await session.wait_diagnostics(uri, 3)
    assert not any(d.code == "H114" for d in third.diagnostics)

    # hover: a task's parameters and methods; an action's precondition and effect
    h = await asyncio.wait_for(client.text_document_hover_async(T.HoverParams(
        T.TextDocumentIdentifier(uri), _pos(text, "(move ?b)", 0))), LIMIT)
    assert h is not None and isinstance(h.contents, T.MarkupContent)
    assert "(:task move :parameters (?b - block))" in h.contents.value
    assert "m-move-again" in h.contents.value and "m-move-base" in h.contents.value
    h = await asyncio.wait_for(client.text_document_hover_async(T.HoverParams(
        T.TextDocumentIdentifier(uri), _pos(text, "(pick ?b)", 0))), LIMIT)
    assert h is not None and isinstance(h.contents, T.MarkupContent)
    assert ":precondition (clear ?b)" in h.contents.value and "(holding ?b)" in h.contents.value

    # definition and references of a predicate (declared once, used in three places)
    loc = await asyncio.wait_for(client.text_document_definition_async(T.DefinitionParams(
        T.TextDocumentIdentifier(uri), _pos(text, "(clear ?b))", 1))), LIMIT)
    assert isinstance(loc, list) and len(loc) == 1
    assert loc[0].uri == uri and loc[0].range.start == _pos(text, "(clear ?b - block)", 0)
    refs = await asyncio.wait_for(client.text_document_references_async(T.ReferenceParams(
        context=T.ReferenceContext(include_declaration=True),
        text_document=T.TextDocumentIdentifier(uri),
        position=_pos(text, "(clear ?b - block)", 0))), LIMIT)
    assert refs is not None
    # the declaration, the preconditions of two methods and pick's, pick's effect, polish's
    # effect -- and the problem's :init (a file of the same domain in the folder)
    assert len([r for r in refs if r.uri == uri]) == 1 + text.count("(clear ?b)")
    assert any(r.uri == ppath.as_uri() for r in refs)

    # the outline: tasks with their methods, actions, predicates, types
    syms = await asyncio.wait_for(client.text_document_document_symbol_async(
        T.DocumentSymbolParams(T.TextDocumentIdentifier(uri))), LIMIT)
    assert syms is not None
    by = {s.name: s for s in syms if isinstance(s, T.DocumentSymbol)}
    assert {"root-stack", "move", "stuck", "pick", "finish", "polish", "clear", "block"} <= set(by)
    assert [c.name for c in by["move"].children or []] == ["m-move-again", "m-move-done", "m-move-base"]
    assert by["move"].kind == T.SymbolKind.Class and by["pick"].kind == T.SymbolKind.Function

    # completion of declared names
    comp = await asyncio.wait_for(client.text_document_completion_async(T.CompletionParams(
        T.TextDocumentIdentifier(uri), _pos(text, "(pick ?b)", 0, inner=3))), LIMIT)
    assert isinstance(comp, T.CompletionList)
    assert "pick" in [i.label for i in comp.items] and "polish" not in [i.label for i in comp.items]

    # formatting: the canonical text (hddl fmt)
    messy = text.replace("(:task move :parameters (?b - block))", "(:task   move\n   :parameters (?b - block) )")
    client.text_document_did_change(T.DidChangeTextDocumentParams(
        text_document=T.VersionedTextDocumentIdentifier(uri=uri, version=4),
        content_changes=[T.TextDocumentContentChangeWholeDocument(text=messy)]))
    edits = await asyncio.wait_for(client.text_document_formatting_async(T.DocumentFormattingParams(
        T.TextDocumentIdentifier(uri), T.FormattingOptions(tab_size=2, insert_spaces=True))), LIMIT)
    import hddl

    assert edits is not None and len(edits) == 1
    assert edits[0].new_text == hddl.dumps(hddl.parse_domain(text), comments=True)
    assert "; ROOT TASK" in edits[0].new_text

    # the problem, checked against the domain found in its folder
    puri = session.open(ppath)
    pd = await session.wait_diagnostics(puri, 1)
    assert not [d for d in pd.diagnostics if d.severity == T.DiagnosticSeverity.Error]
    ptext = ppath.read_text()
    loc = await asyncio.wait_for(client.text_document_definition_async(T.DefinitionParams(
        T.TextDocumentIdentifier(puri), _pos(ptext, "(root-stack a)", 0))), LIMIT)
    assert isinstance(loc, list) and loc[0].uri == uri
    assert loc[0].range.start == _pos(messy, "root-stack :parameters", 0, inner=0)
    # an undeclared object in the problem: an error located in the problem
    bad = ptext.replace("(clear a)", "(clear b)")
    client.text_document_did_change(T.DidChangeTextDocumentParams(
        text_document=T.VersionedTextDocumentIdentifier(uri=puri, version=2),
        content_changes=[T.TextDocumentContentChangeWholeDocument(text=bad)]))
    pd2 = await session.wait_diagnostics(puri, 2)
    errs = [d for d in pd2.diagnostics if d.severity == T.DiagnosticSeverity.Error]
    assert errs and errs[0].range.start.line == 3


def test_syntax_errors_and_missing_domain(tmp_path: Path) -> None:
    run_session(tmp_path, lambda s: _errors(s, tmp_path))


async def _errors(session: Session, tmp_path: Path) -> None:
    path = tmp_path / "broken.hddl"
    text = "(define (domain d)\n  (:task t :parameters (?x)\n"
    uri = session.open(path, text)
    got = await session.wait_diagnostics(uri, 1)
    syntax = [d for d in got.diagnostics if str(d.code).startswith("H0")]
    assert syntax and syntax[0].severity == T.DiagnosticSeverity.Error
    assert syntax[0].range.start.line == 2  # at the end of the text, where ')' is missing
    edits = await asyncio.wait_for(session.client.text_document_formatting_async(
        T.DocumentFormattingParams(T.TextDocumentIdentifier(uri),
                                   T.FormattingOptions(tab_size=2, insert_spaces=True))), LIMIT)
    assert edits is None  # never rewrites a file it cannot read
    # a problem whose domain is nowhere: said so, the syntax still checked
    puri = session.open(tmp_path / "p.hddl", "(define (problem p) (:domain nowhere) (:init))")
    pd = await session.wait_diagnostics(puri, 1)
    assert any("domain 'nowhere' not found" in d.message for d in pd.diagnostics)
    # hostile text: control characters, a non-BMP character before a name, deep nesting
    hostile = "(define (domain 😀d) (:predicates (p)) (:action a :precondition " + "(and " * 3000 + ")" * 3000 + "))\x00"
    huri = session.open(tmp_path / "hostile.hddl", hostile)
    await session.wait_diagnostics(huri, 1)


def test_configured_domain_and_rechecks(tmp_path: Path) -> None:
    """A problem in another folder finds its domain through the ``domain`` option; editing the
    domain checks the open problem again; positions count UTF-16 code units."""
    (tmp_path / "lib").mkdir()
    (tmp_path / "probs").mkdir()
    dpath = tmp_path / "lib" / "the-domain.hddl"
    shutil.copy(FIX / "flawed-domain.hddl", dpath)
    ppath = tmp_path / "probs" / "p.hddl"
    # a non-BMP character before the error on its line: one code point, two UTF-16 units
    ptext = FIX.joinpath("flawed-problem.hddl").read_text().replace(
        "(:init (clear a))", "(:init (clear a) (clear \U0001F600) (clear zz))")
    ppath.write_text(ptext)
    run_session(tmp_path, lambda s: _configured(s, dpath, ppath, ptext),
                options={"domain": str(dpath)})


async def _configured(session: Session, dpath: Path, ppath: Path, ptext: str) -> None:
    puri = session.open(ppath)
    got = await session.wait_diagnostics(puri, 1)
    [err] = [d for d in got.diagnostics
             if d.severity == T.DiagnosticSeverity.Error and "zz" in d.message]
    at = _pos(ptext, "zz", 0, inner=0)
    assert err.range.start == T.Position(line=at.line, character=at.character + 1)
    # the domain opens and changes: the problem is checked again against the new text
    durI = session.open(dpath)
    await session.wait_diagnostics(durI, 1)
    await session.wait_diagnostics(puri, 2)
    text = dpath.read_text().replace("(clear ?b - block)", "(clean ?b - block)")
    session.client.text_document_did_change(T.DidChangeTextDocumentParams(
        text_document=T.VersionedTextDocumentIdentifier(uri=durI, version=2),
        content_changes=[T.TextDocumentContentChangeWholeDocument(text=text)]))
    session.client.text_document_did_save(T.DidSaveTextDocumentParams(
        T.TextDocumentIdentifier(durI)))
    async def problem_sees_change() -> None:
        while True:
            n = len(session.diagnostics.get(puri, []))
            last = session.diagnostics[puri][-1]
            if any("clear" in d.message and d.code == "H114" for d in last.diagnostics):
                return
            await session.wait_diagnostics(puri, n + 1)

    await asyncio.wait_for(problem_sees_change(), LIMIT)


def test_without_the_extra_a_clear_message() -> None:
    import subprocess

    code = ("import sys; sys.modules['pygls'] = None; sys.modules['lsprotocol'] = None;"
            "from hddl.cli import main; sys.exit(main(['lsp']))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert out.returncode == 2
    assert "pip install 'vision2htn[lsp]'" in out.stderr and "Traceback" not in out.stderr
