"""The intent model: step cost against time, and training throughput against a per-step Python loop."""

from __future__ import annotations

import statistics
import time

import torch
from tensordict import TensorDict
from torchrl.modules import set_recurrent_mode

from benchmarks.common import machine_description, median_seconds
from torchrl_fusion.modules import IntentLSTM
from torchrl_fusion.modules.intent.keys import IntentKeys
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


def _seconds_per_update(model: IntentLSTM, data: TensorDict, repeats: int, inner: int = 1) -> float:
    """Median seconds of one ``RUDDERLoss`` update of ``model`` on ``data`` (the authors' optimiser settings)."""
    loss = RUDDERLoss(model)
    optimizer = make_optimizer(model.parameters(), RUDDER_AUTHORS_CODE)
    return median_seconds(
        lambda: optimisation_step(loss, data, optimizer, RUDDER_AUTHORS_CODE), repeats=repeats, inner=inner
    )


def training_throughput(batch: int = 256, steps: int = 50, repeats: int = 7) -> dict:
    episodes = marker_episodes(batch, min_length=steps, max_length=steps, generator=torch.Generator().manual_seed(0))
    out = {}
    for name, cls in [("ours", IntentLSTM), ("per_step_loop", PerStepLoopLSTM)]:
        torch.manual_seed(0)
        seconds = _seconds_per_update(cls(8, 4), episodes, repeats, inner=3)
        out[name] = {"ms_per_update": 1e3 * seconds, "trajectory_steps_per_s": batch * steps / seconds}
    out["speedup"] = out["per_step_loop"]["ms_per_update"] / out["ours"]["ms_per_update"]
    return out


def _full_batch(batch: int, steps: int) -> TensorDict:
    generator = torch.Generator().manual_seed(0)
    return TensorDict(
        {
            "observation": torch.randn(batch, steps, 6, generator=generator),
            "action": torch.randint(3, (batch, steps), generator=generator),
            "mask": torch.ones(batch, steps, dtype=torch.bool),
            "score": torch.randn(batch, 1, generator=generator).expand(batch, steps).clone(),
        },
        [batch, steps],
    )


class _ParallelScanLSTM(IntentLSTM):
    """A stand-in with the recurrence replaced by a cumulative sum (one parallel kernel, not a model): what the update
    costs around the scan."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.cell.scan = lambda cell_input, initial=None: cell_input.cumsum(1)


def update_cost_by_length(lengths=(50, 100, 200, 500, 1000), batch: int = 64, repeats: int = 5) -> dict:
    """Milliseconds per ``RUDDERLoss`` update on ``batch`` padded episodes, against the padded length ``T``, with the
    loss cutting the batch's trailing padding (the current loss) and without (``is_causal = False`` on the model, as
    the loss ran before), on the same model and batches.

    Three batches per ``T``: ``full`` (every episode ``T`` steps), ``varied`` (lengths uniform in ``[T/10, T]``, one of
    them ``T``: a random batch of a DQN run's stored episodes) and ``short`` (lengths in ``[T/10, T/4)``, padded to
    ``T``: a batch of short episodes from a storage whose longest is ``T``). Observations of 6 values, 3 actions.
    """
    out = {}
    for steps in lengths:
        full = _full_batch(batch, steps)
        generator = torch.Generator().manual_seed(1)
        ends = {
            "full": torch.full((batch,), steps),
            "varied": torch.randint(max(2, steps // 10), steps + 1, (batch,), generator=generator).index_fill(
                0, torch.tensor([0]), steps
            ),
            "short": torch.randint(max(2, steps // 10), max(3, steps // 4), (batch,), generator=generator),
        }
        row = {}
        for name, end in ends.items():
            data = full.clone()
            data["mask"] = torch.arange(steps) < end.unsqueeze(-1)
            for version, causal in (("uncut", False), ("cut", True)):
                torch.manual_seed(0)
                model = IntentLSTM(6, 3)
                model.is_causal = causal
                row[f"{name}_{version}_ms"] = 1e3 * _seconds_per_update(model, data, repeats)
            row[f"{name}_speedup"] = row[f"{name}_uncut_ms"] / row[f"{name}_cut_ms"]
        out[steps] = row
    return out


def update_floor(batch: int = 64, steps: int = 500, repeats: int = 7) -> dict:
    """What bounds one exact ``RUDDERLoss`` update on ``batch`` full ``steps``-step episodes, in milliseconds:

    - ``update_ms``: the update as it runs;
    - ``around_scan_ms``: the same update with the recurrence replaced by a parallel cumulative sum — the embedding,
      FiLM, heads, losses, backward and Adam step that any exact update runs too;
    - ``recurrence_matmuls_ms``: the matrix products the recurrence cannot avoid, one ``[batch, H] × [H, H]`` per step
      forward (the gate reads the previous state) and one per step backward (the state's gradient goes through it),
      each waiting for the one before — nothing else of the scan;
    - ``floor_ms``: the sum of the two, a lower bound on any exact update of this model on this machine, however its
      scan is written or compiled; ``best_speedup``: ``update_ms / floor_ms``.
    """
    data = _full_batch(batch, steps)
    out = {"batch": batch, "steps": steps}
    for name, cls in (("update_ms", IntentLSTM), ("around_scan_ms", _ParallelScanLSTM)):
        torch.manual_seed(0)
        out[name] = 1e3 * _seconds_per_update(cls(6, 3), data, repeats)
    hidden = IntentLSTM(6, 3).hidden_size
    state, weight = torch.randn(batch, hidden), torch.randn(hidden, hidden) * 0.1

    def chained_matmuls():
        x = state
        for _ in range(2 * steps):
            x = torch.mm(x, weight)

    out["recurrence_matmuls_ms"] = 1e3 * median_seconds(chained_matmuls, repeats=repeats)
    out["floor_ms"] = out["around_scan_ms"] + out["recurrence_matmuls_ms"]
    out["best_speedup"] = out["update_ms"] / out["floor_ms"]
    return out


def main() -> None:
    """``python -m benchmarks.bench_intent``: :func:`update_cost_by_length`, printed and written to
    ``benchmarks/intent_by_length.json`` with the machine it ran on."""
    import json
    from pathlib import Path

    results = update_cost_by_length()
    for steps, row in results.items():
        print(
            f"T={steps:<5} full {row['full_cut_ms']:7.1f} ms   varied {row['varied_cut_ms']:7.1f} ms   "
            f"short {row['short_cut_ms']:7.1f} ms (padding run: {row['short_uncut_ms']:.1f} ms, x{row['short_speedup']:.2f})"
        )
    floor = update_floor()
    print(
        f"full 64 x 500: update {floor['update_ms']:.1f} ms; around the scan {floor['around_scan_ms']:.1f} ms + the "
        f"recurrence's chained matmuls {floor['recurrence_matmuls_ms']:.1f} ms = floor {floor['floor_ms']:.1f} ms "
        f"(at best x{floor['best_speedup']:.2f} for an exact update)"
    )
    machine = machine_description()
    out = Path(__file__).with_name("intent_by_length.json")
    payload = {"machine": machine, "torch": torch.__version__, "results": results, "floor_64x500": floor}
    out.write_text(json.dumps(payload, indent=2))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
