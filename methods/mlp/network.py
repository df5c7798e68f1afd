"""The MLP's network: a torch ``Sequential`` of ReLU layers with 4 class logits and a size
output, its forward pass on window features and its training with early stopping (see the
module doc of `methods.mlp.detector`)."""
from __future__ import annotations

import math
import time

import numpy as np

__all__ = ["N_CLASSES", "torch_module", "build_network", "forward", "train_network"]

N_CLASSES = 4  # healthy, external_1, external_2, internal (label codes 0..3)


def torch_module():
    """torch, imported on first use: importing it takes seconds, and only this method needs it."""
    import torch

    return torch


def build_network(n_in: int, hidden):
    """inputs -> ``hidden`` ReLU layers -> N_CLASSES + 1 outputs (untrained)."""
    torch = torch_module()
    layers, d = [], n_in
    for h in hidden:
        layers += [torch.nn.Linear(d, int(h)), torch.nn.ReLU()]
        d = int(h)
    layers.append(torch.nn.Linear(d, N_CLASSES + 1))
    return torch.nn.Sequential(*layers)


def forward(net, feats: np.ndarray, mean, std):
    """(log-probabilities (k, nw, 4) float64, size output (k, nw) float64) of ``net`` on raw
    features (k, nw, F), standardised by the training windows' ``mean`` and ``std``."""
    torch = torch_module()
    k, nw, f = feats.shape
    x = ((feats.reshape(-1, f) - mean) / std).astype(np.float32)
    x = np.nan_to_num(x, nan=0.0, posinf=0.0, neginf=0.0)  # bad trials are masked anyway
    with torch.inference_mode():
        out = net(torch.from_numpy(x))
        logp = torch.log_softmax(out[:, :N_CLASSES], dim=1).numpy().astype(np.float64)
        size = out[:, N_CLASSES].numpy().astype(np.float64)
    return logp.reshape(k, nw, N_CLASSES), size.reshape(k, nw)


def train_network(train, validation, hidden, lr, weight_decay, batch_size, size_weight, seed,
                  epochs, patience, log, name: str, t0: float):
    """Train a `build_network` on standardised windows; returns (net (eval mode, the best
    epoch's weights), epochs run, best epoch, best validation loss).

    ``train`` and ``validation`` are (x float32 (N, F), class int64 (N,), size target float32
    (N,), faulty bool (N,)) numpy arrays. Loss: cross-entropy of the class logits plus
    ``size_weight`` x the mean squared error of the size output on the faulty windows. Adam
    (``lr``, ``weight_decay``) on minibatches of ``batch_size`` in a permutation drawn from a
    numpy generator of ``seed`` per epoch (torch seeded with ``seed`` before the weights are
    drawn); at most ``epochs`` epochs, stopping once the validation loss has not improved for
    ``patience``. ``log`` takes the progress lines (``name`` heads them, ``t0`` is the
    perf_counter at which the fit began)."""
    torch = torch_module()
    Xt, Yt, St, Ft = (torch.from_numpy(a) for a in train)
    Xv, Yv, Sv, Fv = (torch.from_numpy(a) for a in validation)
    torch.manual_seed(int(seed))
    net = build_network(Xt.shape[1], hidden)
    opt = torch.optim.Adam(net.parameters(), lr=float(lr), weight_decay=float(weight_decay))
    rng = np.random.default_rng(int(seed))
    ce = torch.nn.functional.cross_entropy
    w = float(size_weight)

    def loss_of(out, y, s, f):
        loss = ce(out[:, :N_CLASSES], y)
        nf = int(f.sum())
        if w > 0 and nf:
            loss = loss + w * ((out[f, N_CLASSES] - s[f]) ** 2).sum() / nf
        return loss

    best, best_epoch, best_state, since = math.inf, -1, None, 0
    n, bs = Xt.shape[0], int(batch_size)
    for epoch in range(1, int(epochs) + 1):
        net.train()
        perm = torch.from_numpy(rng.permutation(n))
        total = 0.0
        for i in range(0, n, bs):
            idx = perm[i:i + bs]
            opt.zero_grad()
            loss = loss_of(net(Xt[idx]), Yt[idx], St[idx], Ft[idx])
            loss.backward()
            opt.step()
            total += float(loss.detach()) * idx.shape[0]
        net.eval()
        with torch.no_grad():
            out = net(Xv)
            vloss = float(loss_of(out, Yv, Sv, Fv))
            vacc = float((out[:, :N_CLASSES].argmax(dim=1) == Yv).float().mean())
        improved = vloss < best
        if improved:
            best, best_epoch, since = vloss, epoch, 0
            best_state = {k: v.detach().clone() for k, v in net.state_dict().items()}
        else:
            since += 1
        log(f"  {name} epoch {epoch}/{epochs}: training loss {total / n:.4f}, "
            f"validation loss {vloss:.4f}, accuracy {vacc:.3f}{' *' if improved else ''} "
            f"({time.perf_counter() - t0:.1f} s)")
        if since >= int(patience):
            log(f"  {name}: early stop, best epoch {best_epoch}")
            break
    net.load_state_dict(best_state)
    net.eval()
    return net, epoch, int(best_epoch), float(best)
