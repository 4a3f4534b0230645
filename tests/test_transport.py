"""Transport over real HTTP (the loopback fake server): wire formats, retries, errors, secrets."""

from __future__ import annotations

import logging
from collections.abc import Iterator
from pathlib import Path

import pytest
from fake_llm_server import FakeLLMServer, error, malformed, stall, text

from vision2htn.cache import ReplyCache
from vision2htn.providers import ErrorKind, ImagePart, ModelRequest, ProviderError, TextPart
from vision2htn.transport import PriceTable, RetryPolicy, Transport

SECRET = "sk-test-DO-NOT-LEAK-1234567890"
JPEGS = [b"\xff\xd8\xff\xe0one\xff\xd9", b"\xff\xd8\xff\xe0two\xff\xd9"]
REQ = ModelRequest(
    "You write HDDL.",
    (TextPart("Frame 1:"), ImagePart(JPEGS[0]), TextPart("Frame 2:"), ImagePart(JPEGS[1]), TextPart("Go.")),
    max_output_tokens=500,
)
SPECS = {
    "openai": "openai:gpt-4o",
    "openai-responses": "openai-responses:gpt-5",
    "anthropic": "anthropic:claude-sonnet-4-5",
    "gemini": "gemini:gemini-2.5-pro",
    "local": "local:qwen-vl",
}
ENV_KEYS = {"OPENAI_API_KEY": SECRET, "ANTHROPIC_API_KEY": SECRET, "GEMINI_API_KEY": SECRET}


@pytest.fixture
def server() -> Iterator[FakeLLMServer]:
    with FakeLLMServer() as srv:
        yield srv


class Sleeps(list[float]):
    def __call__(self, s: float) -> None:
        self.append(s)


def make(srv: FakeLLMServer, tmp_path: Path | None = None, **kw: object) -> tuple[Transport, Sleeps]:
    sleeps = Sleeps()
    base_urls = {p: srv.base_url(p) for p in SPECS}
    t = Transport(
        cache=(tmp_path / "c.sqlite") if tmp_path else None,
        cache_mode="read-write" if tmp_path else "off",
        sleep=sleeps,
        env=ENV_KEYS,
        base_urls=base_urls,
        timeout=kw.pop("timeout", 5.0),  # type: ignore[arg-type]
        **kw,  # type: ignore[arg-type]
    )
    return t, sleeps


@pytest.mark.parametrize("provider", list(SPECS))
def test_roundtrip_each_wire_format(server: FakeLLMServer, provider: str) -> None:
    server.push(text("(define (domain d))", usage=(1000, 100)))
    t, _ = make(server)
    c = t.complete(SPECS[provider], REQ)
    assert c.text == "(define (domain d))" and not c.truncated and not c.cached
    assert c.usage.input_tokens == 1000 and c.usage.output_tokens == 100
    (rec,) = server.requests
    assert rec.model == SPECS[provider].split(":", 1)[1]
    assert rec.system == "You write HDDL."
    assert rec.images == JPEGS
    assert "Frame 2:" in rec.text
    auth = {
        "anthropic": ("x-api-key", SECRET),
        "gemini": ("x-goog-api-key", SECRET),
    }.get(provider, ("authorization", f"Bearer {SECRET}"))
    if provider == "local":
        assert "authorization" not in rec.headers
    else:
        assert rec.headers[auth[0]] == auth[1]


@pytest.mark.parametrize("provider", list(SPECS))
def test_truncated_reply_is_reported(server: FakeLLMServer, provider: str) -> None:
    server.push(text("(define (domain d) (:task", truncated=True))
    t, _ = make(server)
    c = t.complete(SPECS[provider], REQ)
    assert c.truncated
    assert c.finish_reason in {"length", "incomplete:max_output_tokens", "max_tokens", "MAX_TOKENS"}


def test_429_retry_after_then_success(server: FakeLLMServer) -> None:
    server.push(error("rate_limit", retry_after=3), error("rate_limit", retry_after_ms=1500), text("ok"))
    t, sleeps = make(server)
    c = t.complete(SPECS["openai"], REQ)
    assert c.text == "ok" and len(server.requests) == 3
    assert sleeps == [3.0, 1.5]
    assert [r.status for r in c.http] == [429, 429, 200]


def test_retry_after_is_capped_at_60s(server: FakeLLMServer) -> None:
    server.push(error("rate_limit", retry_after=3600), text("ok"))
    t, sleeps = make(server)
    t.complete(SPECS["anthropic"], REQ)
    assert sleeps == [60.0]


def test_gemini_retry_delay_is_honoured(server: FakeLLMServer) -> None:
    server.push(error("rate_limit", retry_delay="7s"), text("ok"))
    t, sleeps = make(server)
    assert t.complete(SPECS["gemini"], REQ).text == "ok"
    assert sleeps == [7.0]


def test_500s_back_off_exponentially_with_seeded_jitter(server: FakeLLMServer) -> None:
    server.push(error("server"), error("server"), error("server"), text("ok"))
    t, sleeps = make(server, retry=RetryPolicy(base_delay=1.0, jitter=0.25, seed=3))
    assert t.complete(SPECS["openai"], REQ).text == "ok"
    assert len(sleeps) == 3
    for n, s in enumerate(sleeps):
        assert 0.75 * 2**n <= s <= 1.25 * 2**n
    # the same seed and request give the same waits
    server.push(error("server"), error("server"), error("server"), text("ok"))
    t2, sleeps2 = make(server, retry=RetryPolicy(base_delay=1.0, jitter=0.25, seed=3))
    t2.complete(SPECS["openai"], REQ)
    assert sleeps2 == sleeps


def test_anthropic_529_is_retried(server: FakeLLMServer) -> None:
    server.push(error("overloaded"), text("ok"))
    t, _ = make(server)
    c = t.complete(SPECS["anthropic"], REQ)
    assert [r.status for r in c.http] == [529, 200]


def test_timeout_is_retried(server: FakeLLMServer) -> None:
    # a stall far past the read timeout, and a timeout the retried reply meets on any load
    server.push(stall(30.0), text("ok"))
    t, sleeps = make(server, timeout=1.0)
    c = t.complete(SPECS["openai"], REQ)
    assert c.text == "ok" and c.http[0].error == "timeout" and len(sleeps) == 1


def test_connection_error_is_retried_then_fails(tmp_path: Path) -> None:
    sleeps = Sleeps()
    t = Transport(
        cache_mode="off",
        env=ENV_KEYS,
        base_urls={"openai": "http://127.0.0.1:9/v1"},  # discard port: nothing listens
        sleep=sleeps,
        retry=RetryPolicy(max_attempts=3),
    )
    with pytest.raises(ProviderError) as exc:
        t.complete(SPECS["openai"], REQ)
    assert exc.value.kind is ErrorKind.CONNECTION and exc.value.attempts == 3
    assert len(sleeps) == 2


def test_malformed_json_is_retried(server: FakeLLMServer) -> None:
    server.push(malformed(), text("ok"))
    t, _ = make(server)
    c = t.complete(SPECS["openai"], REQ)
    assert c.text == "ok" and c.http[0].error == "malformed"


@pytest.mark.parametrize("provider", ["openai", "openai-responses", "anthropic", "gemini"])
def test_quota_errors_are_not_retried(server: FakeLLMServer, provider: str) -> None:
    server.push(error("quota", retry_after=1), text("never sent"))
    t, sleeps = make(server)
    with pytest.raises(ProviderError) as exc:
        t.complete(SPECS[provider], REQ)
    assert exc.value.kind is ErrorKind.QUOTA
    assert len(server.requests) == 1 and sleeps == []


@pytest.mark.parametrize("kind", ["bad_request", "auth"])
def test_client_errors_are_not_retried(server: FakeLLMServer, kind: str) -> None:
    server.push(error(kind))
    t, sleeps = make(server)
    with pytest.raises(ProviderError) as exc:
        t.complete(SPECS["openai"], REQ)
    assert not exc.value.retryable and len(server.requests) == 1 and sleeps == []


def test_gives_up_after_max_attempts(server: FakeLLMServer) -> None:
    server.push(*[error("server")] * 4)
    t, sleeps = make(server, retry=RetryPolicy(max_attempts=4))
    with pytest.raises(ProviderError) as exc:
        t.complete(SPECS["gemini"], REQ)
    assert exc.value.kind is ErrorKind.SERVER and exc.value.attempts == 4 and len(sleeps) == 3


def test_missing_key_fails_before_any_request(server: FakeLLMServer) -> None:
    t = Transport(cache_mode="off", env={}, base_urls={"openai": server.base_url()})
    with pytest.raises(ProviderError) as exc:
        t.complete(SPECS["openai"], REQ)
    assert exc.value.kind is ErrorKind.CONFIG and "OPENAI_API_KEY" in str(exc.value)
    assert server.requests == []


def test_base_url_from_environment(server: FakeLLMServer) -> None:
    server.push(text("ok"))
    t = Transport(cache_mode="off", env={**ENV_KEYS, "ANTHROPIC_BASE_URL": server.base_url()})
    assert t.complete(SPECS["anthropic"], REQ).text == "ok"


def test_cost_estimate_known_and_unknown(server: FakeLLMServer, tmp_path: Path) -> None:
    server.push(text("a", usage=(1_000_000, 1_000_000)), text("b"))
    t, _ = make(server)
    c = t.complete("openai:gpt-4o", REQ)
    assert c.cost_usd == pytest.approx(12.50)
    c2 = t.complete("openai:a-model-with-no-price", REQ)
    assert c2.cost_usd is None  # unknown, not zero
    override = tmp_path / "prices.toml"
    override.write_text('[openai]\n"a-model-with-no-price" = { input = 1.0, output = 2.0 }\n')
    prices = PriceTable.load(override)
    assert prices.cost("openai", "a-model-with-no-price", c2.usage) == pytest.approx((1200 + 600) / 1e6)
    assert prices.price("openai", "gpt-4o") is not None  # the shipped table is kept
    assert prices.written


def test_secrets_never_in_logs_completion_or_cache(
    server: FakeLLMServer, tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    caplog.set_level(logging.DEBUG)
    server.push(error("rate_limit", retry_after=0), error("auth"))
    t, _ = make(server, tmp_path)
    with pytest.raises(ProviderError) as exc:
        t.complete(SPECS["openai"], REQ)
    server.push(text("fine"))
    c = t.complete(SPECS["anthropic"], REQ)
    t.close()
    assert server.requests[0].headers["authorization"] == f"Bearer {SECRET}"
    assert SECRET not in caplog.text
    assert SECRET not in str(exc.value)
    assert SECRET not in c.model_dump_json()
    for f in tmp_path.iterdir():
        assert SECRET.encode() not in f.read_bytes(), f


def test_error_message_echoing_the_key_is_redacted() -> None:
    from vision2htn.transport import redact

    assert redact(f"bad key {SECRET}", [SECRET]) == "bad key ***"


def test_cache_hit_sends_nothing(server: FakeLLMServer, tmp_path: Path) -> None:
    server.push(text("first"))
    t, _ = make(server, tmp_path)
    a = t.complete(SPECS["gemini"], REQ)
    b = t.complete(SPECS["gemini"], REQ)
    assert (a.cached, b.cached) == (False, True) and b.text == "first"
    assert len(server.requests) == 1 and t.requests_sent == 1
    assert a.request_key == b.request_key == t.key_for(SPECS["gemini"], REQ)


def test_replay_mode_hit_and_miss(server: FakeLLMServer, tmp_path: Path) -> None:
    server.push(text("stored"))
    t, _ = make(server, tmp_path)
    t.complete(SPECS["openai"], REQ)
    t.close()
    replay = Transport(
        cache=ReplyCache(tmp_path / "c.sqlite"), cache_mode="replay", env={}, base_urls={"openai": server.base_url()}
    )
    assert replay.complete(SPECS["openai"], REQ).text == "stored"  # no key needed, nothing sent
    other = ModelRequest("You write HDDL.", (TextPart("something else"),))
    with pytest.raises(ProviderError) as exc:
        replay.complete(SPECS["openai"], other)
    assert exc.value.kind is ErrorKind.REPLAY_MISS
    assert len(server.requests) == 1


def test_cache_key_changes_with_images_and_model(server: FakeLLMServer) -> None:
    t, _ = make(server)
    other_image = ModelRequest(REQ.system, (*REQ.parts[:3], ImagePart(b"\xff\xd8other\xff\xd9"), REQ.parts[4]), max_output_tokens=500)
    k = t.key_for(SPECS["openai"], REQ)
    assert k != t.key_for(SPECS["openai"], other_image)
    assert k != t.key_for("openai:gpt-4.1", REQ)
    assert k != t.key_for(SPECS["openai-responses"].replace("gpt-5", "gpt-4o"), REQ)
    assert k == t.key_for(SPECS["openai"], ModelRequest(REQ.system, REQ.parts, max_output_tokens=500))


def test_cache_write_failure_keeps_the_reply(server: FakeLLMServer, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from vision2htn.cache import CacheError

    server.push(text("ok"))
    t, _ = make(server, tmp_path)
    events: list[str] = []
    t.on_event = events.append

    def broken_put(*a: object, **k: object) -> None:
        raise CacheError("cannot write the reply cache x: disk I/O error")

    monkeypatch.setattr(t.cache, "put", broken_put)
    assert t.complete(SPECS["openai"], REQ).text == "ok"
    assert any("not cached" in e for e in events)
