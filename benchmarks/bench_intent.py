"""The intent model: step cost against time, and training throughput against a per-step Python loop."""

from __future__ import annotations

import statistics
import time

import torch
from tensordict import TensorDict
from torchrl.modules import set_recurrent_mode

from benchmarks.common import median_seconds
from torchrl_fusion.modules import IntentLSTM, RUDDERCell
from torchrl_fusion.modules.intent.intent_lstm import IntentKeys
from torchrl_fusion.objectives import RUDDER_AUTHORS_CODE, RUDDERLoss, make_optimizer, optimisation_step
from torchrl_fusion.testing import marker_episodes


def step_cost(times=(10, 1000), window: int = 50, features: int = 26, actions: int = 5, episodes: int = 5) -> dict:
    """Median step time at step ``t`` in an episode: carried state (ours) vs re-running the prefix (naive).

    Ours: the median over ``episodes`` episodes of the median over the ``window`` steps from ``t``.
    """
    torch.manual_seed(0)
    model = IntentLSTM(features, actions)
    update = model.update_module()
    horizon = max(times) + window
    observations = torch.randn(horizon, 1, features)
    samples = {t: [] for t in times}
    with torch.no_grad():
        for _ in range(episodes):
            per_step = []
            state = torch.zeros(1, 64)
            for t in range(horizon):
                start = time.perf_counter()
                td = TensorDict(
                    observation=observations[t],
                    intent_state=state,
                    action=torch.zeros(1, dtype=torch.long),
                    batch_size=[1],
                )
                model(td)
                state = update(td)["next", "intent_state"]
                per_step.append(time.perf_counter() - start)
            for t in times:
                samples[t].append(statistics.median(per_step[t : t + window]))
    ours = {t: statistics.median(values) for t, values in samples.items()}

    def naive(t: int) -> float:
        # Q'(s_t, a) for every a by running the whole prefix once per candidate action.
        prefix = TensorDict(
            observation=observations[: t + 1, 0].expand(actions, t + 1, features).clone(),
            action=torch.zeros(actions, t + 1, dtype=torch.long),
            batch_size=[actions, t + 1],
        )
        prefix["action"][:, -1] = torch.arange(actions)

        def run():
            with torch.no_grad(), set_recurrent_mode(True):
                model(prefix.copy())

        return median_seconds(run, repeats=5, inner=3)

    naive_cost = {t: naive(t) for t in times}
    first, last = times
    return {
        "ours_us": {t: 1e6 * v for t, v in ours.items()},
        "naive_us": {t: 1e6 * v for t, v in naive_cost.items()},
        "ours_ratio": ours[last] / ours[first],
        "naive_ratio": naive_cost[last] / naive_cost[first],
    }


class PerStepLoopLSTM(IntentLSTM):
    """The same model, but sequence mode runs a plain per-time-step Python loop under autograd."""

    def _forward_sequence(self, tensordict):
        keys: IntentKeys = self.keys
        features = self.features(self.observation(tensordict), tensordict.batch_size)
        actions = tensordict.get(keys.action)
        state = features.new_zeros(features.shape[0], self.hidden_size)
        values, lookaheads = [], []
        for t in range(features.shape[1]):
            x = self.film(features[:, t], actions[:, t])
            state = self.cell.step(self.cell.cell_input(x), state)
            values.append(self.value_head(state))
            lookaheads.append(self.lookahead_head(state))
        mask = tensordict.get(keys.mask).unsqueeze(-1)
        tensordict.set(keys.value, torch.where(mask, torch.stack(values, 1), 0.0))
        tensordict.set(keys.lookahead, torch.where(mask, torch.stack(lookaheads, 1), 0.0))
        return tensordict


def training_throughput(batch: int = 256, steps: int = 50, repeats: int = 7) -> dict:
    episodes = marker_episodes(batch, min_length=steps, max_length=steps, generator=torch.Generator().manual_seed(0))
    out = {}
    for name, cls in [("ours", IntentLSTM), ("per_step_loop", PerStepLoopLSTM)]:
        torch.manual_seed(0)
        model = cls(8, 4)
        loss = RUDDERLoss(model)
        optimizer = make_optimizer(model.parameters(), RUDDER_AUTHORS_CODE)
        seconds = median_seconds(
            lambda: optimisation_step(loss, episodes, optimizer, RUDDER_AUTHORS_CODE), repeats=repeats, inner=3
        )
        out[name] = {"ms_per_update": 1e3 * seconds, "trajectory_steps_per_s": batch * steps / seconds}
    out["speedup"] = out["per_step_loop"]["ms_per_update"] / out["ours"]["ms_per_update"]
    return out


class FiveKernelScan(torch.autograd.Function):
    """The scan as it was before the two-kernel reverse: five kernels a step in the reverse loop (the reference the
    benchmark measures against, side by side)."""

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


class _FiveKernelCell(RUDDERCell):
    def scan(self, cell_input, initial=None):
        if initial is None:
            initial = cell_input.new_zeros((cell_input.shape[0], self.hidden_size))
        return FiveKernelScan.apply(cell_input, initial, self.recurrent_weight, self.recurrent_bias)


def update_cost_by_length(
    lengths=(50, 100, 200, 500, 1000), batch: int = 64, features: int = 6, actions: int = 3, repeats: int = 5
) -> dict:
    """Milliseconds per ``RUDDERLoss`` update on ``batch`` whole episodes, against episode length, the previous scan
    (five kernels a reverse step) beside the current one (two), on the same model and batch.

    Two batches per length ``T``: every episode ``T`` steps long, and a batch of lengths drawn uniformly from
    ``[T/10, T]`` padded to ``T`` (a DQN run's stored episodes vary as it learns), where the previous loss ran the
    padding and the current one cuts it.
    """
    out = {}
    for steps in lengths:
        generator = torch.Generator().manual_seed(0)
        full = TensorDict(
            {
                "observation": torch.randn(batch, steps, features, generator=generator),
                "action": torch.randint(actions, (batch, steps), generator=generator),
                "mask": torch.ones(batch, steps, dtype=torch.bool),
                "score": torch.randn(batch, 1, generator=generator).expand(batch, steps).clone(),
            },
            [batch, steps],
        )
        varied = full.clone()
        ends = torch.randint(max(4, steps // 10), steps + 1, (batch,), generator=generator)
        varied["mask"] = torch.arange(steps) < ends.unsqueeze(-1)
        row = {}
        for name, batch_td in (("full", full), ("varied", varied)):
            for version in ("previous", "current"):
                torch.manual_seed(0)
                model = IntentLSTM(features, actions)
                if version == "previous":
                    model.cell.__class__ = _FiveKernelCell
                    # the previous loss ran every padded step: pad the batch's longest episode to the full length
                    padded = batch_td.clone()
                    padded["mask"][0] = True
                    padded["score"][0] = padded["score"][0, 0]
                    data = padded
                else:
                    data = batch_td
                loss = RUDDERLoss(model)
                optimizer = make_optimizer(model.parameters(), RUDDER_AUTHORS_CODE)
                seconds = median_seconds(
                    lambda: optimisation_step(loss, data, optimizer, RUDDER_AUTHORS_CODE), repeats=repeats, inner=1
                )
                row[f"{name}_{version}_ms"] = 1e3 * seconds
            row[f"{name}_speedup"] = row[f"{name}_previous_ms"] / row[f"{name}_current_ms"]
        out[steps] = row
    return out
