"""The one optimiser step of the four trainers."""

import torch

from ccfg.models.training import optimiser_step


def _model_and_loss(seed=0):
    torch.manual_seed(seed)
    model = torch.nn.Sequential(torch.nn.Linear(4, 8), torch.nn.ReLU(), torch.nn.Linear(8, 1))
    x, y = torch.randn(16, 4), torch.randn(16, 1)
    return model, lambda: torch.nn.functional.mse_loss(model(x), y)


def test_the_step_is_the_loop_it_replaces():
    runs = []
    for helper in (False, True):
        model, loss_fn = _model_and_loss()
        opt = torch.optim.AdamW(model.parameters(), lr=1e-2)
        sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=1e-2, total_steps=5)
        losses = []
        for _ in range(5):
            loss = loss_fn()
            if helper:
                losses.append(optimiser_step(opt, loss, sched))
            else:
                opt.zero_grad()
                loss.backward()
                opt.step()
                sched.step()
                losses.append(float(loss.detach()))
        runs.append((losses, [p.detach().clone() for p in model.parameters()]))
    assert runs[0][0] == runs[1][0]
    assert all(torch.equal(a, b) for a, b in zip(runs[0][1], runs[1][1]))


def test_clipping_bounds_the_gradient_norm():
    model, loss_fn = _model_and_loss()
    opt = torch.optim.SGD(model.parameters(), lr=0.0)
    optimiser_step(opt, 1e3 * loss_fn(), clip_norm=0.5)
    norm = torch.linalg.vector_norm(torch.stack([torch.linalg.vector_norm(p.grad) for p in model.parameters()]))
    assert float(norm) <= 0.5 + 1e-6
