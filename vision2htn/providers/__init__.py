"""Model providers over HTTP, one module per API, behind a lazy string-keyed registry.

A model spec is ``PROVIDER:MODEL`` with an optional ``@BASE_URL``:

=====================  =====================================================
``openai:MODEL``       OpenAI Chat Completions
``openai-responses:M`` OpenAI Responses API
``anthropic:MODEL``    Anthropic Messages API
``gemini:MODEL``       Gemini ``generateContent``
``local:MODEL@URL``    OpenAI-compatible servers (vLLM, Ollama, LM Studio, llama.cpp)
=====================  =====================================================

>>> spec = parse_spec("local:llama3.2-vision@http://127.0.0.1:11434/v1")
>>> spec.provider, spec.model, spec.base_url
('local', 'llama3.2-vision', 'http://127.0.0.1:11434/v1')
>>> get_provider("anthropic").env_key
'ANTHROPIC_API_KEY'

Provider modules are imported only when used, so ``import vision2htn.providers`` is cheap.
"""

from __future__ import annotations

import importlib
import os
from collections.abc import Mapping
from dataclasses import dataclass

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
)

__all__ = [
    "PROVIDERS",
    "ErrorKind",
    "HttpRequest",
    "ImagePart",
    "ModelRequest",
    "ModelSpec",
    "Provider",
    "ProviderError",
    "ProviderReply",
    "SpecError",
    "TextPart",
    "Usage",
    "get_provider",
    "is_provider_spec",
    "parse_spec",
    "resolve_base_url",
    "resolve_key",
]

#: spec prefix -> "module:ATTRIBUTE" of the provider object
PROVIDERS: dict[str, str] = {
    "openai": "vision2htn.providers.openai:PROVIDER",
    "openai-responses": "vision2htn.providers.openai_responses:PROVIDER",
    "anthropic": "vision2htn.providers.anthropic:PROVIDER",
    "gemini": "vision2htn.providers.gemini:PROVIDER",
    "local": "vision2htn.providers.local:PROVIDER",
}

_LOADED: dict[str, Provider] = {}


class SpecError(ValueError):
    """A model spec that names no known provider or is malformed."""


@dataclass(frozen=True, slots=True)
class ModelSpec:
    """A parsed ``PROVIDER:MODEL[@BASE_URL]``."""

    provider: str
    model: str
    base_url: str | None = None

    def __str__(self) -> str:
        at = f"@{self.base_url}" if self.base_url else ""
        return f"{self.provider}:{self.model}{at}"


def is_provider_spec(spec: str) -> bool:
    """True when ``spec`` starts with a registered provider prefix."""
    prefix, sep, _ = spec.partition(":")
    return bool(sep) and prefix.strip().lower() in PROVIDERS


def parse_spec(spec: str | ModelSpec) -> ModelSpec:
    """Parse a model spec; raise :class:`SpecError` with the accepted forms when it is wrong."""
    if isinstance(spec, ModelSpec):
        return spec
    prefix, sep, rest = spec.strip().partition(":")
    prefix = prefix.strip().lower()
    if not sep or prefix not in PROVIDERS:
        known = ", ".join(f"{p}:MODEL" for p in PROVIDERS)
        raise SpecError(f"unknown model spec {spec!r}: expected one of {known} (local:MODEL@URL)")
    model, at, url = rest.partition("@")
    model = model.strip()
    if not model:
        raise SpecError(f"model spec {spec!r} names no model after '{prefix}:'")
    base_url = url.strip() or None
    if at and not base_url:
        raise SpecError(f"model spec {spec!r} has '@' but no base URL after it")
    if base_url and not base_url.startswith(("http://", "https://")):
        raise SpecError(f"model spec {spec!r}: the base URL must start with http:// or https://")
    return ModelSpec(prefix, model, base_url)


def get_provider(name: str) -> Provider:
    """The provider object for a spec prefix (imported on first use)."""
    name = name.lower()
    if name not in _LOADED:
        target = PROVIDERS.get(name)
        if target is None:
            raise SpecError(f"unknown provider {name!r}: known are {', '.join(PROVIDERS)}")
        module, _, attr = target.partition(":")
        _LOADED[name] = getattr(importlib.import_module(module), attr)
    return _LOADED[name]


def resolve_base_url(
    spec: ModelSpec, *, override: str | None = None, env: Mapping[str, str] | None = None
) -> str:
    """The base URL: an explicit override, then the spec's ``@URL``, then the provider's
    environment variable (e.g. ``OPENAI_BASE_URL``), then the provider's default."""
    env = os.environ if env is None else env
    provider = get_provider(spec.provider)
    if override:
        return override
    if spec.base_url:
        return spec.base_url
    if provider.env_base_url and env.get(provider.env_base_url):
        return env[provider.env_base_url]
    return provider.default_base_url


def resolve_key(spec: ModelSpec, *, env: Mapping[str, str] | None = None) -> str | None:
    """The API key from the provider's environment variable; a CONFIG :class:`ProviderError`
    naming the variable when a required key is missing."""
    env = os.environ if env is None else env
    provider = get_provider(spec.provider)
    if provider.env_key is None:
        return None
    key = env.get(provider.env_key, "").strip()
    if key:
        return key
    if not provider.key_required:
        return None
    raise ProviderError(
        ErrorKind.CONFIG,
        f"{provider.env_key} is not set: export it to use {spec} (no request was sent)",
        provider=spec.provider,
    )
