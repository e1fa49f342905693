"""Adam's step without `torch.optim.Optimizer.step`'s Python: the update's three small optimizers
(actor, twin critics, α; a handful of tensors each) spend about as long in that wrapper as in the
fused kernel (one step of the actor's tensors alone: 0.07 ms by ``opt.step()``, 0.04 ms here; the
default update 0.90× its time on one thread, 0.93× on two: ``benchmarks/adam_step.py``). `adam_step`
calls the same kernel on the same tensors, so the numbers and the optimizer's ``state_dict`` are
those of ``opt.step()`` bit for bit (tested)."""
from __future__ import annotations

import torch


def fast_path(opt: torch.optim.Optimizer) -> bool:
    """Whether `adam_step` may skip ``opt.step()``: one parameter group of a fused Adam without
    amsgrad, maximize, weight decay, capturable or differentiable mode, and no step hooks."""
    if type(opt) is not torch.optim.Adam or len(opt.param_groups) != 1:
        return False
    g = opt.param_groups[0]
    return bool(g["fused"]) and not (g["amsgrad"] or g["maximize"] or g["capturable"] or g["differentiable"]
                                     or g["weight_decay"] or g.get("decoupled_weight_decay", False)) \
        and not (opt._optimizer_step_pre_hooks or opt._optimizer_step_post_hooks)


def zero_grad(opt: torch.optim.Optimizer) -> None:
    """``opt.zero_grad(set_to_none=True)``."""
    for group in opt.param_groups:
        for p in group["params"]:
            p.grad = None


def adam_step(opt: torch.optim.Optimizer) -> None:
    """``opt.step()``: for a `fast_path` optimizer whose parameters with gradients all have their
    state (after the first step), one ``torch._fused_adam_`` call as `torch.optim.Adam`'s fused path
    makes it (steps incremented first, lr a float, no grad scaling); otherwise ``opt.step()``."""
    if not fast_path(opt):
        opt.step()
        return
    group = opt.param_groups[0]
    params = [p for p in group["params"] if p.grad is not None]
    states = [opt.state.get(p) for p in params]
    if not params or any(s is None or "step" not in s for s in states) or isinstance(group["lr"], torch.Tensor):
        opt.step()
        return
    steps = [s["step"] for s in states]
    torch._foreach_add_(steps, 1)
    beta1, beta2 = group["betas"]
    torch._fused_adam_(params, [p.grad for p in params], [s["exp_avg"] for s in states],
                       [s["exp_avg_sq"] for s in states], [], steps, amsgrad=False, lr=group["lr"],
                       beta1=float(beta1), beta2=float(beta2), weight_decay=0.0, eps=group["eps"],
                       maximize=False, grad_scale=None, found_inf=None)
