"""Pure provider tests: build_request / parse_response / parse_error per wire format."""

from __future__ import annotations

import base64
import json

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vision2htn.providers import (
    PROVIDERS,
    ErrorKind,
    ImagePart,
    ModelRequest,
    ModelSpec,
    ProviderError,
    SpecError,
    TextPart,
    get_provider,
    is_provider_spec,
    parse_spec,
    resolve_base_url,
    resolve_key,
)

JPEG = b"\xff\xd8\xff\xe0fake-jpeg-bytes\xff\xd9"
REQ = ModelRequest(
    system="You write HDDL.",
    parts=(TextPart("Frame 1:"), ImagePart(JPEG), TextPart("Write the methods.")),
    max_output_tokens=1234,
    temperature=0.2,
    seed=42,
)


@pytest.mark.parametrize(
    ("spec", "expected"),
    [
        ("openai:gpt-4o", ModelSpec("openai", "gpt-4o")),
        ("openai-responses:gpt-5", ModelSpec("openai-responses", "gpt-5")),
        ("anthropic:claude-sonnet-4-5", ModelSpec("anthropic", "claude-sonnet-4-5")),
        ("gemini:gemini-2.5-pro", ModelSpec("gemini", "gemini-2.5-pro")),
        ("local:qwen2.5-vl@http://127.0.0.1:8000/v1", ModelSpec("local", "qwen2.5-vl", "http://127.0.0.1:8000/v1")),
        (" OpenAI:gpt-4o ", ModelSpec("openai", "gpt-4o")),
    ],
)
def test_parse_spec(spec: str, expected: ModelSpec) -> None:
    assert parse_spec(spec) == expected
    assert is_provider_spec(spec.strip())


@pytest.mark.parametrize("bad", ["gpt-4o", "mystery:model", "openai:", "local:m@", "local:m@ftp://x"])
def test_parse_spec_errors(bad: str) -> None:
    with pytest.raises(SpecError) as exc:
        parse_spec(bad)
    assert repr(bad) in str(exc.value) or bad in str(exc.value)


def test_registry_is_lazy_and_complete() -> None:
    for name in PROVIDERS:
        assert get_provider(name).name == name
    with pytest.raises(SpecError):
        get_provider("nope")


def test_missing_key_is_a_clear_config_error() -> None:
    with pytest.raises(ProviderError) as exc:
        resolve_key(parse_spec("anthropic:claude-sonnet-4-5"), env={})
    assert exc.value.kind is ErrorKind.CONFIG
    assert "ANTHROPIC_API_KEY" in str(exc.value)
    assert resolve_key(parse_spec("gemini:g"), env={"GEMINI_API_KEY": "k"}) == "k"
    # local servers need no key
    assert resolve_key(parse_spec("local:m@http://127.0.0.1:1/v1"), env={}) is None


def test_base_url_precedence() -> None:
    spec = parse_spec("openai:gpt-4o")
    assert resolve_base_url(spec, env={}) == "https://api.openai.com/v1"
    assert resolve_base_url(spec, env={"OPENAI_BASE_URL": "http://127.0.0.1:9/v1"}) == "http://127.0.0.1:9/v1"
    assert resolve_base_url(spec, override="http://x/v1", env={"OPENAI_BASE_URL": "y"}) == "http://x/v1"
    assert resolve_base_url(parse_spec("local:m@http://h:1/v1"), env={}) == "http://h:1/v1"


def test_openai_chat_request() -> None:
    r = get_provider("openai").build_request(REQ, model="gpt-4o", base_url="http://h/v1/")
    assert r.url == "http://h/v1/chat/completions"
    body = r.json
    assert body["model"] == "gpt-4o"
    assert body["max_completion_tokens"] == 1234 and body["seed"] == 42 and body["temperature"] == 0.2
    assert body["messages"][0] == {"role": "system", "content": "You write HDDL."}
    content = body["messages"][1]["content"]
    assert [c["type"] for c in content] == ["text", "image_url", "text"]
    url = content[1]["image_url"]["url"]
    assert url.startswith("data:image/jpeg;base64,")
    assert base64.b64decode(url.split(",", 1)[1]) == JPEG
    assert "authorization" not in {k.lower() for k in r.headers}
    assert get_provider("openai").auth_headers("sk-1") == {"authorization": "Bearer sk-1"}


def test_local_uses_max_tokens() -> None:
    r = get_provider("local").build_request(REQ, model="m", base_url="http://h/v1")
    assert r.json["max_tokens"] == 1234 and "max_completion_tokens" not in r.json
    assert get_provider("local").auth_headers(None) == {}


def test_responses_request() -> None:
    r = get_provider("openai-responses").build_request(REQ, model="gpt-5", base_url="http://h/v1")
    assert r.url == "http://h/v1/responses"
    assert r.json["instructions"] == "You write HDDL."
    assert r.json["max_output_tokens"] == 1234
    assert "seed" not in r.json  # the Responses API has no seed
    parts = r.json["input"][0]["content"]
    assert [p["type"] for p in parts] == ["input_text", "input_image", "input_text"]
    assert base64.b64decode(parts[1]["image_url"].split(",", 1)[1]) == JPEG


def test_anthropic_request() -> None:
    r = get_provider("anthropic").build_request(REQ, model="claude-x", base_url="http://h/v1")
    assert r.url == "http://h/v1/messages"
    assert r.headers["anthropic-version"] == "2023-06-01"
    assert r.json["system"] == "You write HDDL." and r.json["max_tokens"] == 1234
    blocks = r.json["messages"][0]["content"]
    assert blocks[1]["type"] == "image"
    assert blocks[1]["source"]["media_type"] == "image/jpeg"
    assert base64.b64decode(blocks[1]["source"]["data"]) == JPEG
    assert get_provider("anthropic").auth_headers("k") == {"x-api-key": "k"}


def test_gemini_request() -> None:
    r = get_provider("gemini").build_request(REQ, model="gemini-2.5-pro", base_url="http://h/v1beta")
    assert r.url == "http://h/v1beta/models/gemini-2.5-pro:generateContent"
    assert "key=" not in r.url  # the key goes in a header
    assert r.json["systemInstruction"]["parts"][0]["text"] == "You write HDDL."
    assert r.json["generationConfig"] == {"maxOutputTokens": 1234, "temperature": 0.2, "seed": 42}
    parts = r.json["contents"][0]["parts"]
    assert base64.b64decode(parts[1]["inlineData"]["data"]) == JPEG
    assert parts[1]["inlineData"]["mimeType"] == "image/jpeg"
    assert get_provider("gemini").auth_headers("k") == {"x-goog-api-key": "k"}


def _j(obj: object) -> bytes:
    return json.dumps(obj).encode()


def test_parse_openai_reply_and_truncation() -> None:
    p = get_provider("openai")
    body = {
        "id": "c1",
        "model": "gpt-4o-2024-08-06",
        "choices": [{"message": {"content": "(define)"}, "finish_reason": "length"}],
        "usage": {
            "prompt_tokens": 10,
            "completion_tokens": 5,
            "prompt_tokens_details": {"cached_tokens": 4},
            "completion_tokens_details": {"reasoning_tokens": 2},
        },
    }
    r = p.parse_response(_j(body))
    assert r.text == "(define)" and r.truncated and r.finish_reason == "length"
    assert (r.usage.input_tokens, r.usage.output_tokens) == (10, 5)
    assert (r.usage.cached_input_tokens, r.usage.reasoning_tokens) == (4, 2)
    assert r.model == "gpt-4o-2024-08-06" and r.response_id == "c1"


def test_parse_responses_reply() -> None:
    p = get_provider("openai-responses")
    body = {
        "id": "r1",
        "status": "incomplete",
        "incomplete_details": {"reason": "max_output_tokens"},
        "output": [
            {"type": "reasoning", "summary": []},
            {"type": "message", "content": [{"type": "output_text", "text": "a"}, {"type": "output_text", "text": "b"}]},
        ],
        "usage": {"input_tokens": 7, "output_tokens": 3, "output_tokens_details": {"reasoning_tokens": 1}},
    }
    r = p.parse_response(_j(body))
    assert r.text == "ab" and r.truncated and r.finish_reason == "incomplete:max_output_tokens"
    assert r.usage.reasoning_tokens == 1
    done = p.parse_response(_j({**body, "status": "completed", "incomplete_details": None}))
    assert not done.truncated


def test_parse_anthropic_reply() -> None:
    p = get_provider("anthropic")
    body = {
        "content": [{"type": "thinking", "thinking": "..."}, {"type": "text", "text": "hi"}],
        "stop_reason": "max_tokens",
        "usage": {"input_tokens": 3, "cache_read_input_tokens": 10, "output_tokens": 2},
    }
    r = p.parse_response(_j(body))
    assert r.text == "hi" and r.truncated
    assert r.usage.input_tokens == 13 and r.usage.cached_input_tokens == 10


def test_parse_gemini_reply() -> None:
    p = get_provider("gemini")
    body = {
        "candidates": [
            {
                "content": {"parts": [{"text": "plan", "thought": True}, {"text": "(define"}, {"text": ")"}]},
                "finishReason": "MAX_TOKENS",
            }
        ],
        "usageMetadata": {"promptTokenCount": 100, "candidatesTokenCount": 20, "thoughtsTokenCount": 5},
    }
    r = p.parse_response(_j(body))
    assert r.text == "(define)" and r.truncated
    assert r.usage.output_tokens == 25 and r.usage.reasoning_tokens == 5
    with pytest.raises(ProviderError) as exc:
        p.parse_response(_j({"promptFeedback": {"blockReason": "SAFETY"}}))
    assert exc.value.kind is ErrorKind.BAD_REQUEST


@pytest.mark.parametrize("name", list(PROVIDERS))
def test_malformed_body(name: str) -> None:
    with pytest.raises(ProviderError) as exc:
        get_provider(name).parse_response(b"{not json")
    assert exc.value.kind is ErrorKind.MALFORMED and exc.value.retryable
    with pytest.raises(ProviderError):
        get_provider(name).parse_response(b'{"unexpected": true}')


@pytest.mark.parametrize(
    ("name", "status", "body", "kind"),
    [
        ("openai", 429, {"error": {"code": "insufficient_quota", "type": "insufficient_quota", "message": "quota"}}, ErrorKind.QUOTA),
        ("openai", 429, {"error": {"code": "rate_limit_exceeded", "message": "slow down"}}, ErrorKind.RATE_LIMIT),
        ("openai-responses", 429, {"error": {"code": "insufficient_quota", "message": "q"}}, ErrorKind.QUOTA),
        ("openai", 500, {"error": {"message": "boom"}}, ErrorKind.SERVER),
        ("openai", 401, {"error": {"message": "bad key"}}, ErrorKind.AUTH),
        ("openai", 400, {"error": {"message": "bad"}}, ErrorKind.BAD_REQUEST),
        ("anthropic", 529, {"type": "error", "error": {"type": "overloaded_error", "message": "Overloaded"}}, ErrorKind.OVERLOADED),
        ("anthropic", 429, {"type": "error", "error": {"type": "rate_limit_error", "message": "m", "details": {"error_code": "enforced_spend_limit_reached"}}}, ErrorKind.QUOTA),
        ("anthropic", 400, {"type": "error", "error": {"type": "invalid_request_error", "message": "You have reached your specified API usage limits."}}, ErrorKind.QUOTA),
        ("anthropic", 402, {"type": "error", "error": {"type": "billing_error", "message": "pay"}}, ErrorKind.QUOTA),
        ("anthropic", 409, {"type": "error", "error": {"type": "conflict_error", "message": "c"}}, ErrorKind.CONFLICT),
        ("gemini", 408, {"error": {"code": 408, "message": "t"}}, ErrorKind.TIMEOUT),
        ("gemini", 503, {"error": {"code": 503, "message": "u", "status": "UNAVAILABLE"}}, ErrorKind.OVERLOADED),
    ],
)
def test_parse_error_kinds(name: str, status: int, body: dict[str, object], kind: ErrorKind) -> None:
    err = get_provider(name).parse_error(status, {}, _j(body))
    assert err.kind is kind
    assert err.status == status
    assert err.retryable == (kind in {ErrorKind.RATE_LIMIT, ErrorKind.SERVER, ErrorKind.OVERLOADED, ErrorKind.CONFLICT, ErrorKind.TIMEOUT})


def test_gemini_retry_info_and_daily_quota() -> None:
    p = get_provider("gemini")

    def body(quota_id: str) -> bytes:
        return _j(
            {
                "error": {
                    "code": 429,
                    "status": "RESOURCE_EXHAUSTED",
                    "message": "quota",
                    "details": [
                        {"@type": "type.googleapis.com/google.rpc.QuotaFailure", "violations": [{"quotaId": quota_id}]},
                        {"@type": "type.googleapis.com/google.rpc.RetryInfo", "retryDelay": "17s"},
                    ],
                }
            }
        )

    minute = p.parse_error(429, {}, body("GenerateRequestsPerMinutePerProjectPerModel"))
    assert minute.kind is ErrorKind.RATE_LIMIT and minute.retry_after == 17.0
    day = p.parse_error(429, {}, body("GenerateRequestsPerDayPerProjectPerModel-FreeTier"))
    assert day.kind is ErrorKind.QUOTA and not day.retryable


def test_retry_after_headers() -> None:
    p = get_provider("openai")
    assert p.parse_error(429, {"Retry-After-Ms": "250"}, b"{}").retry_after == 0.25
    assert p.parse_error(429, {"retry-after": "2"}, b"{}").retry_after == 2.0
    assert p.parse_error(429, {"retry-after": "Wed, 21 Oct 2015 07:28:00 GMT"}, b"{}").retry_after == 0.0
    assert p.parse_error(429, {}, b"not json").message == "not json"


def test_canonical_request_hashes_images() -> None:
    canon = REQ.canonical()
    text = json.dumps(canon)
    assert base64.b64encode(JPEG).decode() not in text
    assert canon["parts"][1]["image_sha256"] == ImagePart(JPEG).sha256


# --- properties ----------------------------------------------------------------------------



@settings(max_examples=40, deadline=None)
@given(reply=st.text(max_size=200), truncated=st.booleans())
def test_every_wire_format_round_trips_reply_text(reply: str, truncated: bool) -> None:
    from fake_llm_server import Step, _ok_body

    wires = {"openai": "openai", "local": "openai", "openai-responses": "responses", "anthropic": "anthropic", "gemini": "gemini"}
    for name, wire in wires.items():
        body = _ok_body(wire, Step("text", text=reply, truncated=truncated), "m")
        r = get_provider(name).parse_response(json.dumps(body).encode())
        assert r.text == reply and r.truncated == truncated


@settings(max_examples=60, deadline=None)
@given(attempt=st.integers(1, 12), retry_after=st.one_of(st.none(), st.floats(0, 1e5)), seed=st.integers(0, 99))
def test_retry_delay_is_bounded(attempt: int, retry_after: float | None, seed: int) -> None:
    import random

    from vision2htn.transport import RetryPolicy

    p = RetryPolicy(seed=seed)
    d = p.delay(attempt, retry_after, random.Random(seed))
    assert 0.0 <= d <= p.max_delay
    if retry_after is not None:
        assert d == min(retry_after, 60.0)
