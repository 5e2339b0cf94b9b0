"""sensecost: reinforcement learning in the presence of sensing costs.

The package reproduces chapter 4 of the thesis "Reinforcement Learning in the Presence of
Sensing Costs" with exact tabular kernels, and lets researchers run new experiments on the
same footing. Importing it registers the named maps as Gymnasium envs
(``sensecost/cliff1-v0`` and so on).
"""

__version__ = "0.1.0"

from sensecost.version import kernel_version  # noqa: E402

#: A hash of the code that decides what a run computes (``sensecost.version``); part of
#: every cache key.
KERNEL_VERSION = kernel_version()

import sensecost.envs.gym  # noqa: E402,F401  (registers sensecost/<name>-v0)

#: The Python API (docs/api.md), imported on first use: ``sensecost.run_spec``,
#: ``sensecost.load``, ``sensecost.compare``, ``sensecost.Results``.
_API = ("run_spec", "load", "compare", "Results", "Comparison", "RunsFailed", "SpecError")


def __getattr__(name: str):
    if name in _API:
        import sensecost.api

        return getattr(sensecost.api, name)
    raise AttributeError(f"module 'sensecost' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *_API])
