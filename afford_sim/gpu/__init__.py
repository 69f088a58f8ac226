"""GPU paths (torch, an optional extra): multi-affordance detection on a CUDA device.

``afford-sim detect --device cuda`` and ``afford-sim demo --device cuda`` score with
:func:`score_multi_torch` when torch sees a GPU, and fall back to the compiled CPU path, saying
why, when it does not (:func:`resolve_device`). The scores equal the compiled path's; the tests
check that on the CPU. torch is imported only when a function here runs.
"""

from afford_sim.gpu.multi import (
    DEVICES,
    PRECISIONS,
    is_device,
    resolve_device,
    score_multi_torch,
    score_torch,
)

__all__ = [
    "DEVICES",
    "PRECISIONS",
    "is_device",
    "resolve_device",
    "score_multi_torch",
    "score_torch",
]
