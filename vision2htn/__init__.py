"""vision2htn — learn hierarchical task networks (HDDL) from visual demonstrations.

>>> import vision2htn
>>> callable(vision2htn.learn)
True
>>> {"learn", "evaluate", "run_example", "LearnResult", "LearnStatus"} <= set(dir(vision2htn))
True

The public API is imported lazily, so ``import vision2htn`` stays fast; ``dir(vision2htn)``
lists it (for tab completion in notebooks).
"""

from __future__ import annotations

import importlib as _importlib

# not typing.TYPE_CHECKING: `vision2htn --help` need not import typing
TYPE_CHECKING = False
if TYPE_CHECKING:  # pragma: no cover
    from typing import Any

    from .demos import Demonstration as Demonstration
    from .demos import discover_demos as discover_demos
    from .evaluation import Evaluation as Evaluation
    from .evaluation import ProblemResult as ProblemResult
    from .evaluation import ProblemStatus as ProblemStatus
    from .evaluation import evaluate as evaluate
    from .learning import Attempt as Attempt
    from .learning import AttemptStatus as AttemptStatus
    from .learning import LearnError as LearnError
    from .learning import LearnOptions as LearnOptions
    from .learning import LearnResult as LearnResult
    from .learning import LearnStatus as LearnStatus
    from .learning import learn as learn
    from .pipeline import PipelineError as PipelineError
    from .pipeline import PipelineResult as PipelineResult
    from .pipeline import run_example as run_example
    from .providers import ErrorKind as ErrorKind
    from .providers import ProviderError as ProviderError

__version__ = "0.1.0"

_LAZY: dict[str, str] = {
    "learn": "vision2htn.learning",
    "LearnResult": "vision2htn.learning",
    "LearnStatus": "vision2htn.learning",
    "LearnOptions": "vision2htn.learning",
    "LearnError": "vision2htn.learning",
    "Attempt": "vision2htn.learning",
    "AttemptStatus": "vision2htn.learning",
    "evaluate": "vision2htn.evaluation",
    "Evaluation": "vision2htn.evaluation",
    "ProblemResult": "vision2htn.evaluation",
    "ProblemStatus": "vision2htn.evaluation",
    "run_example": "vision2htn.pipeline",
    "PipelineResult": "vision2htn.pipeline",
    "PipelineError": "vision2htn.pipeline",
    "discover_demos": "vision2htn.demos",
    "Demonstration": "vision2htn.demos",
    "ProviderError": "vision2htn.providers",
    "ErrorKind": "vision2htn.providers",
}


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'vision2htn' has no attribute {name!r}")
    value = getattr(_importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    # the public API, loaded or not; submodules already imported stay visible too
    subs = [k for k, v in globals().items() if type(v) is type(_importlib) and not k.startswith("_")]
    return sorted({*_LAZY, "__version__", *subs})


__all__ = list(_LAZY)
