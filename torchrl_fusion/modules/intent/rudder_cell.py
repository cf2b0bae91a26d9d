"""The RUDDER LSTM cell: forget and output gates fixed to 1, identity output activation."""

from __future__ import annotations

import torch
from torch import nn

__all__ = ["RUDDERCell", "rudder_scan"]


class _RUDDERScan(torch.autograd.Function):
    """``c_t = c_{t-1} + σ(c_{t-1} Rᵀ + b) ⊙ ci_t`` over all ``t``, with a hand-written backward.

    Autograd through a Python loop records ~5 nodes per step; this Function runs the loop twice
    with no graph (forward and reverse), writes every step into time-major buffers in place
    (``out=``, no strided copies) and accumulates ``∂L/∂R`` in one matmul at the end.
    """

    @staticmethod
    def forward(ctx, cell_input, initial, recurrent_weight, recurrent_bias):
        inputs = cell_input.transpose(0, 1).contiguous()  # [T, B, H]: one copy instead of T strided reads
        steps = inputs.shape[0]
        states = cell_input.new_empty((steps + 1, *initial.shape))
        gates = cell_input.new_empty((steps, *initial.shape))
        states[0] = initial
        weight_t = recurrent_weight.t()
        for t in range(steps):
            torch.addmm(recurrent_bias, states[t], weight_t, out=gates[t])
            torch.sigmoid(gates[t], out=gates[t])
            torch.addcmul(states[t], gates[t], inputs[t], out=states[t + 1])
        ctx.save_for_backward(inputs, states, gates, recurrent_weight)
        return states[1:].transpose(0, 1)

    @staticmethod
    def backward(ctx, grad_states):
        inputs, states, gates, recurrent_weight = ctx.saved_tensors
        grads = grad_states.transpose(0, 1).contiguous()
        steps = inputs.shape[0]
        grad_input = torch.empty_like(gates)  # time-major
        grad_pre = torch.empty_like(gates)  # ∂L/∂z_t, z_t = c_{t-1} Rᵀ + b
        grad_c = torch.zeros_like(states[0])
        for t in reversed(range(steps)):
            grad_c += grads[t]
            gate = gates[t]
            torch.mul(grad_c, gate, out=grad_input[t])
            # σ'(z) = σ(1 − σ): grad_z = grad_c ⊙ ci ⊙ σ ⊙ (1 − σ)
            torch.mul(grad_input[t], inputs[t], out=grad_pre[t])
            grad_pre[t].sub_(grad_pre[t] * gate)  # ⊙ (1 − σ)
            grad_c = torch.addmm(grad_c, grad_pre[t], recurrent_weight)
        flat_grad = grad_pre.reshape(-1, grad_pre.shape[-1])
        grad_weight = flat_grad.t() @ states[:-1].reshape(-1, states.shape[-1])
        grad_bias = flat_grad.sum(0)
        return grad_input.transpose(0, 1), grad_c, grad_weight, grad_bias


def rudder_scan(
    cell_input: torch.Tensor, initial: torch.Tensor, recurrent_weight: torch.Tensor, recurrent_bias: torch.Tensor
) -> torch.Tensor:
    """Runs the RUDDER recurrence over a batch of sequences.

    Args:
        cell_input (torch.Tensor): ``ci_t = tanh(W_ci x_t + b_ci)`` for every step, ``[B, T, H]``.
        initial (torch.Tensor): ``c_{-1}``, ``[B, H]``.
        recurrent_weight (torch.Tensor): ``R_ig``, ``[H, H]``.
        recurrent_bias (torch.Tensor): ``b_ig``, ``[H]``.

    Returns:
        the cell states (equal to the hidden states) ``c_0 … c_{T-1}``, ``[B, T, H]``.
    """
    return _RUDDERScan.apply(cell_input, initial, recurrent_weight, recurrent_bias)


class RUDDERCell(nn.Module):
    """The LSTM cell of RUDDER (Arjona-Medina et al.) in the configuration of the paper's code.

    - cell input with input weights only: ``ci_t = tanh(W_ci x_t + b_ci)``;
    - input gate with recurrent weights only: ``ig_t = σ(R_ig h_{t-1} + b_ig)``;
    - forget gate and output gate fixed to 1, identity output activation:
      ``c_t = c_{t-1} + ig_t ⊙ ci_t`` and ``h_t = c_t``.

    Since ``h_t = c_t`` the cell carries a single state tensor. The cell input of every step is
    computed in one matmul (it does not depend on the state); only the gate is recurrent.
    Initialisation as in the authors' code: ``W_ci, R_ig ~ N(0, 0.1)``, ``b_ci ~ N(0, 1)``,
    ``b_ig ~ N(-5, 1)`` (the input gate starts almost closed).

    Args:
        input_size (int): size of ``x_t``.
        hidden_size (int, optional): number of units. Defaults to 64.

    Examples:
        >>> cell = RUDDERCell(8, 16)
        >>> states = cell.scan(cell.cell_input(torch.randn(4, 10, 8)))
        >>> states.shape
        torch.Size([4, 10, 16])
    """

    def __init__(self, input_size: int, hidden_size: int = 64) -> None:
        super().__init__()
        self.input_size = int(input_size)
        self.hidden_size = int(hidden_size)
        self.input_weight = nn.Parameter(torch.empty(hidden_size, input_size))
        self.input_bias = nn.Parameter(torch.empty(hidden_size))
        self.recurrent_weight = nn.Parameter(torch.empty(hidden_size, hidden_size))
        self.recurrent_bias = nn.Parameter(torch.empty(hidden_size))
        self.reset_parameters()

    def reset_parameters(self) -> None:
        with torch.no_grad():
            self.input_weight.normal_(0.0, 0.1)
            self.input_bias.normal_(0.0, 1.0)
            self.recurrent_weight.normal_(0.0, 0.1)
            self.recurrent_bias.normal_(-5.0, 1.0)

    def cell_input(self, x: torch.Tensor) -> torch.Tensor:
        """``ci = tanh(W_ci x + b_ci)`` for any leading shape."""
        return torch.tanh(nn.functional.linear(x, self.input_weight, self.input_bias))

    def input_gate(self, state: torch.Tensor) -> torch.Tensor:
        """``ig = σ(R_ig h + b_ig)`` for the previous state ``h = c``."""
        return torch.sigmoid(nn.functional.linear(state, self.recurrent_weight, self.recurrent_bias))

    def step(self, cell_input: torch.Tensor, state: torch.Tensor) -> torch.Tensor:
        """One step: ``c_t = c_{t-1} + ig_t ⊙ ci_t``; ``cell_input`` may carry extra leading dims (candidates)."""
        gate = self.input_gate(state)
        while gate.ndim < cell_input.ndim:
            gate, state = gate.unsqueeze(-2), state.unsqueeze(-2)
        return state + gate * cell_input

    def scan(self, cell_input: torch.Tensor, initial: torch.Tensor | None = None) -> torch.Tensor:
        """All states of ``[B, T, H]`` cell inputs from ``initial`` (zeros by default)."""
        if initial is None:
            initial = cell_input.new_zeros((cell_input.shape[0], self.hidden_size))
        return rudder_scan(cell_input, initial, self.recurrent_weight, self.recurrent_bias)

    def extra_repr(self) -> str:
        return f"input_size={self.input_size}, hidden_size={self.hidden_size}"
