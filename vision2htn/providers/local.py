"""OpenAI-compatible servers (``local:MODEL@http://HOST:PORT/v1``): vLLM, Ollama, LM Studio,
llama.cpp.

The wire format is Chat Completions with ``max_tokens`` (which every such server understands).
No key is needed; ``LOCAL_API_KEY`` is sent as a bearer token when set.  The base URL comes from
the spec (``@URL``), else ``LOCAL_BASE_URL``, else ``http://127.0.0.1:8000/v1``.
"""

from __future__ import annotations

from typing import ClassVar

from .openai import OpenAIChat

__all__ = ["PROVIDER", "LocalChat"]


class LocalChat(OpenAIChat):
    name: ClassVar[str] = "local"
    env_key: ClassVar[str | None] = "LOCAL_API_KEY"
    key_required: ClassVar[bool] = False
    env_base_url: ClassVar[str | None] = "LOCAL_BASE_URL"
    default_base_url: ClassVar[str] = "http://127.0.0.1:8000/v1"
    max_tokens_field: ClassVar[str] = "max_tokens"
    image_detail: ClassVar[str | None] = None


PROVIDER = LocalChat()
