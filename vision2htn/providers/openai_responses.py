"""The OpenAI Responses API (``openai-responses:MODEL``).

The system prompt goes as ``instructions``; images as ``input_image`` parts with a data URL; the
limit is ``max_output_tokens``.  A reply cut off by it has ``status: "incomplete"`` and
``incomplete_details.reason: "max_output_tokens"``.  The API has no seed parameter.

>>> from vision2htn.providers.base import ModelRequest, TextPart
>>> r = PROVIDER.build_request(ModelRequest("sys", (TextPart("hi"),)), model="gpt-5",
...                            base_url="https://api.openai.com/v1")
>>> r.url, r.json["instructions"]
('https://api.openai.com/v1/responses', 'sys')
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

from .base import (
    ErrorKind,
    HttpRequest,
    ImagePart,
    ModelRequest,
    Provider,
    ProviderError,
    ProviderReply,
    TextPart,
    Usage,
    as_int,
    error_object,
    load_json,
)
from .openai import QUOTA_CODES

__all__ = ["PROVIDER", "OpenAIResponses"]


class OpenAIResponses(Provider):
    name: ClassVar[str] = "openai-responses"
    env_key: ClassVar[str | None] = "OPENAI_API_KEY"
    env_base_url: ClassVar[str | None] = "OPENAI_BASE_URL"
    default_base_url: ClassVar[str] = "https://api.openai.com/v1"

    def build_request(self, request: ModelRequest, *, model: str, base_url: str) -> HttpRequest:
        content: list[dict[str, Any]] = []
        for p in request.parts:
            if isinstance(p, TextPart):
                content.append({"type": "input_text", "text": p.text})
            elif isinstance(p, ImagePart):
                content.append({"type": "input_image", "image_url": p.data_url(), "detail": "auto"})
        body: dict[str, Any] = {
            "model": model,
            "input": [{"role": "user", "content": content}],
            "max_output_tokens": request.max_output_tokens,
            "store": False,
        }
        if request.system:
            body["instructions"] = request.system
        if request.temperature is not None:
            body["temperature"] = request.temperature
        return HttpRequest(
            "POST", base_url.rstrip("/") + "/responses", body, {"content-type": "application/json"}
        )

    def auth_headers(self, key: str | None) -> dict[str, str]:
        return {"authorization": f"Bearer {key}"} if key else {}

    def parse_response(self, body: bytes) -> ProviderReply:
        data = load_json(body)
        if not isinstance(data, dict) or not isinstance(data.get("output"), list):
            raise ProviderError(
                ErrorKind.MALFORMED, f"no output list in the reply: {str(data)[:200]}",
                provider=self.name,
            )
        status = data.get("status")
        if status == "failed":
            err = data.get("error") or {}
            code = str(err.get("code") or "")
            kind = ErrorKind.RATE_LIMIT if code == "rate_limit_exceeded" else ErrorKind.SERVER
            raise ProviderError(kind, f"response failed: {err.get('message') or code}", provider=self.name)
        texts: list[str] = []
        for item in data["output"]:
            if not isinstance(item, dict) or item.get("type") != "message":
                continue  # reasoning items and tool calls carry no answer text
            for c in item.get("content") or []:
                if isinstance(c, dict) and c.get("type") == "output_text":
                    texts.append(str(c.get("text", "")))
                elif isinstance(c, dict) and c.get("type") == "refusal":
                    texts.append(str(c.get("refusal", "")))
        reason = (data.get("incomplete_details") or {}).get("reason")
        finish = f"incomplete:{reason}" if status == "incomplete" else (status if isinstance(status, str) else None)
        u = data.get("usage") or {}
        out_details = u.get("output_tokens_details") or {}
        in_details = u.get("input_tokens_details") or {}
        usage = Usage(
            input_tokens=as_int(u.get("input_tokens")),
            output_tokens=as_int(u.get("output_tokens")),
            reasoning_tokens=as_int(out_details.get("reasoning_tokens")),
            cached_input_tokens=as_int(in_details.get("cached_tokens")),
        )
        return ProviderReply(
            text="".join(texts),
            finish_reason=finish,
            truncated=status == "incomplete" and reason == "max_output_tokens",
            usage=usage,
            model=data.get("model") if isinstance(data.get("model"), str) else None,
            response_id=data.get("id") if isinstance(data.get("id"), str) else None,
        )

    def parse_error(self, status: int, headers: Mapping[str, str], body: bytes) -> ProviderError:
        err = super().parse_error(status, headers, body)
        obj = error_object(body)
        if {str(obj.get("code") or ""), str(obj.get("type") or "")} & QUOTA_CODES:
            err.kind = ErrorKind.QUOTA
        return err


PROVIDER = OpenAIResponses()
