"""Several independent MLPs of one shape, evaluated as one: the critics of both agents.

Each layer multiplies an (n, B, ·) batch by (n, ·, ·) weights, so n networks cost the small-op
overhead of one (which dominates on a CPU at these sizes). The networks share nothing but the call.
"""

from __future__ import annotations

import torch
from torch import nn


class StackedMLP(nn.Module):
    """n MLPs with layer sizes `sizes` and `activation` between layers; forward gives (n, B) when the
    last size is 1, else (n, B, out).

    gains=None initialises like nn.Linear (uniform ±1/√fan_in, weights and biases: the TD3 author's
    networks); a list of gains, one per layer, initialises each network's weights orthogonally with
    zero biases (CleanRL's PPO).
    """

    def __init__(self, n: int, sizes: list[int], activation: type[nn.Module], gains: list[float] | None = None):
        super().__init__()
        self.activation = activation()
        self.weights, self.biases = nn.ParameterList(), nn.ParameterList()
        for layer, (n_in, n_out) in enumerate(zip(sizes[:-1], sizes[1:])):
            w, b = torch.empty(n, n_in, n_out), torch.empty(n, 1, n_out)
            if gains is None:
                bound = n_in**-0.5
                w.uniform_(-bound, bound), b.uniform_(-bound, bound)
            else:
                for net in range(n):
                    nn.init.orthogonal_(w[net], gains[layer])
                b.zero_()
            self.weights.append(nn.Parameter(w))
            self.biases.append(nn.Parameter(b))

    def forward(self, x: torch.Tensor) -> torch.Tensor:  # x: (B, in), the same input for every network
        x = x.expand(len(self.weights[0]), -1, -1)
        for i, (w, b) in enumerate(zip(self.weights, self.biases)):
            x = torch.baddbmm(b, x, w)
            x = self.activation(x) if i < len(self.weights) - 1 else x
        return x.squeeze(-1) if x.shape[-1] == 1 else x
