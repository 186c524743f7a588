"""The optimiser step every trainer takes (transfer auto-encoder, classifiers and GAT; rotation prior).

Training only: serving never imports this module (``tests/models/transfer/test_serving_imports.py``).
"""

from __future__ import annotations

import torch
from torch.optim.lr_scheduler import LRScheduler


def optimiser_step(opt: torch.optim.Optimizer, loss: torch.Tensor, scheduler: LRScheduler | None = None,
                   clip_norm: float | None = None) -> float:
    """One step on ``loss`` (its forward pass already run): clear the gradients, backpropagate, clip the
    gradient norm to ``clip_norm`` if given, step the optimiser, then the ``scheduler``.

    Returns:
        The loss as a float, for the caller's bookkeeping.
    """
    opt.zero_grad(set_to_none=True)
    loss.backward()
    if clip_norm is not None:
        torch.nn.utils.clip_grad_norm_([p for group in opt.param_groups for p in group["params"]], clip_norm)
    opt.step()
    if scheduler is not None:
        scheduler.step()
    return float(loss.detach())
