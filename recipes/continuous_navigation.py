"""Recipe `continuous_navigation`: dynamic policy fusion on continuous actions, end to end, on the point-mass 2D
navigation (:class:`torchrl_fusion.envs.PointNavigationEnv`, the grid's layout and wishes with a velocity action).

Usage: python recipes/continuous_navigation.py [--modes preference avoidance mixed] [--seeds 100 ... 109]
                                               [--episodes 100] [--run-dir runs/continuous_navigation] [--frames 10000]
                                               [--intent-updates 1500] [--morl-alpha 0.5] [--morl-updates 6000]

The algorithm, as it runs here:

1. **Task policy**: SAC (torchrl's ``SACLoss``, a ``TanhNormal`` ``ProbabilisticActor``, two Q-networks); every complete
   training episode is written to a :class:`~torchrl_fusion.data.TrajectoryStorage`. Trained once per run directory
   and reused by every mode.
2. **Feedback**: the simulated human scores every stored episode from its recorded region signals (graded).
3. **Intent model**: :class:`~torchrl_fusion.modules.ContinuousIntentLSTM` (the action is an input: ``Q'(s, a)`` for any
   ``a``) on the agent's cell one-hot, trained by :class:`~torchrl_fusion.objectives.RUDDERLoss` on the scored episodes.
4. **Settings from stored data**: :func:`~torchrl_fusion.calibration.calibrate_continuous_fusion` — the discrete
   calibration's rules and constants (chosen on the discrete environments' tuning seeds, never on this env).
5. **MORL**: SAC trained offline on the stored transitions relabelled with ``α·r_env + (1−α)·r_h`` (``--morl-alpha``
   0.5 and 6,000 updates, the discrete MORL's defaults).
6. **Evaluation** on ``--seeds`` × ``--episodes`` greedy episodes: SAC alone, the intent policy alone (RUDDER: argmax
   ``Q'`` over uniform candidates), MORL, static fusion (``T_ψ = T_max / 2``) and dynamic fusion
   (:class:`~torchrl_fusion.modules.ContinuousFusedActor` + :class:`~torchrl_fusion.transforms.DynamicTemperature`),
   with 95 % t-intervals over the seeds; writes ``<run-dir>/results.json`` and prints the table.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch
from torchrl.envs import Compose, InitTracker, TransformedEnv
from tqdm.auto import tqdm

from torchrl_fusion.calibration.continuous import calibrate_continuous_fusion
from torchrl_fusion.data import TrajectoryStorage
from torchrl_fusion.envs import PointNavigationEnv, episode_return
from torchrl_fusion.envs.registrations import GridCellOneHot
from torchrl_fusion.evaluation import evaluate_policy
from torchrl_fusion.evaluation.retention import retention
from torchrl_fusion.evaluation.statistics import interval
from torchrl_fusion.feedback import SimulatedHuman
from torchrl_fusion.modules import ContinuousFusedActor, ContinuousIntentLSTM, IntentKeys
from torchrl_fusion.modules.intent.continuous import action_bounds
from torchrl_fusion.objectives import RUDDERLoss
from torchrl_fusion.pipeline.cli import recipe_main
from torchrl_fusion.pipeline.morl import relabel_transitions
from torchrl_fusion.pipeline.sac import SACSettings, make_sac_actor, make_sac_qvalue, train_offline_sac, train_sac
from torchrl_fusion.transforms import DynamicTemperature

METHODS = ("sac", "rudder", "morl", "static", "dynamic")
WISH_METRIC = {"preference": "desired_steps", "avoidance": "undesired_steps", "mixed": "wish_score"}
NUM_CANDIDATES = 32
GRID = 10


def task_policy(run_dir: Path, frames: int, seed: int):
    """The SAC actor of ``run_dir`` (trained now if the run has none) and its trajectory storage."""
    spec = PointNavigationEnv().action_spec
    torch.manual_seed(seed)  # the networks' initial weights: with train_sac's seeding, the whole run is reproducible
    actor = make_sac_actor("observation", 4, spec)
    weights, storage_path = run_dir / "sac.pt", run_dir / "trajectories"
    if weights.exists() and (storage_path / "trajectories.json").exists():
        actor.load_state_dict(torch.load(weights, weights_only=True))
        return actor, TrajectoryStorage.load(storage_path)
    storage = TrajectoryStorage(frames + 1_000, storage_path)
    summary = train_sac(
        lambda: PointNavigationEnv(batch_size=[8], seed=seed),
        actor,
        make_sac_qvalue("observation", 4, 2),
        storage,
        SACSettings(total_frames=frames),
        seed=seed,
    )
    torch.save(actor.state_dict(), weights)
    print(f"[sac] {summary['frames']} frames, {summary['stored_episodes']} episodes stored")
    return actor, storage


def train_intent(episodes, updates: int, seed: int) -> ContinuousIntentLSTM:
    """RUDDER on the scored episodes: the intent model reads the agent's cell (one-hot) and the action."""
    torch.manual_seed(seed)
    intent = ContinuousIntentLSTM(
        GRID * GRID,
        2,
        action_spec=PointNavigationEnv().action_spec,
        feature_extractor=GridCellOneHot(GRID),
        keys=IntentKeys(observation="position"),
    )
    loss = RUDDERLoss(intent)
    optimizer = torch.optim.Adam(loss.parameters(), lr=1e-3)
    generator = torch.Generator().manual_seed(seed)
    for _ in tqdm(range(updates), desc="train_intent", mininterval=2.0):
        batch = episodes[torch.randint(episodes.shape[0], (64,), generator=generator)]
        value = sum(v for k, v in loss(batch).items() if k.startswith("loss_"))
        optimizer.zero_grad(set_to_none=True)
        value.backward()
        optimizer.step()
    return intent


def train_morl(storage, intent, alpha: float, updates: int, seed: int):
    """The MORL baseline: SAC trained offline on the stored transitions relabelled with ``α·r_env + (1−α)·r_h``."""
    steps = relabel_transitions(storage, intent, alpha)
    steps = steps.exclude("intent_value", "intent_value_lookahead", "mask", ("next", "intent_reward"))
    torch.manual_seed(seed)
    actor = make_sac_actor("observation", 4, PointNavigationEnv().action_spec)
    train_offline_sac(steps, actor, make_sac_qvalue("observation", 4, 2), updates, seed=seed)
    return actor


def make_actor(method: str, sac, intent, settings, morl=None):
    spec = PointNavigationEnv().action_spec
    if method == "sac":
        return sac
    if method == "morl":
        return morl
    temperature = {"rudder": settings.t_min, "static": settings.t_max / 2, "dynamic": None}[method]
    return ContinuousFusedActor(
        sac.module[0],
        intent,
        spec,
        task_temperature=settings.t_task,
        intent_temperature=temperature,
        num_candidates=NUM_CANDIDATES,
        fusion="intent" if method == "rudder" else "geometric",
    )


def make_env(intent, settings, seed: int, episodes: int):
    schedule = DynamicTemperature(settings.t_min, settings.t_max, slope=settings.slope, eta=settings.eta)
    return TransformedEnv(
        PointNavigationEnv(batch_size=[episodes], seed=seed),
        Compose(InitTracker(), intent.make_tensordict_primer(), schedule),
    )


def episode_metrics(human: SimulatedHuman):
    def wish_score(episode):
        return float(human.score(episode.unsqueeze(0))[0][0])

    return {
        "score": episode_return,
        "reached": lambda e: float(e["next", "terminated"].any()),
        "desired_steps": lambda e: float(e["next", "in_desired"].sum()),
        "undesired_steps": lambda e: float(e["next", "in_undesired"].sum()),
        "wish_score": wish_score,
    }


def evaluate_mode(mode, sac, storage, args) -> dict:
    human = SimulatedHuman(mode)
    episodes = storage.episodes(storage.episode_ids)
    scores, _ = human.score(episodes)
    episodes.set("score", scores.reshape(-1, 1, 1).expand(*episodes.shape, 1).clone())
    started = time.time()
    intent = train_intent(episodes, args.intent_updates, seed=args.intent_seed)
    intent_seconds = time.time() - started
    with torch.no_grad():
        low, high = action_bounds(PointNavigationEnv().action_spec, 2)
        settings = calibrate_continuous_fusion(
            episodes, sac.module[0], intent, low, high, num_candidates=NUM_CANDIDATES
        )
    print(f"[{mode}] calibrated: {settings.fusion_settings()} (g_auc {settings.measured['g_auc']:.3f})")
    morl = train_morl(storage, intent, args.morl_alpha, args.morl_updates, seed=args.intent_seed)
    metrics = episode_metrics(human)
    per_seed = {method: {name: [] for name in metrics} for method in METHODS}
    with torch.no_grad():
        for seed in args.seeds:
            for method in METHODS:
                torch.manual_seed(seed)  # the candidates' draws
                out = evaluate_policy(
                    make_env(intent, settings, seed, args.episodes),
                    make_actor(method, sac, intent, settings, morl),
                    args.episodes,
                    metrics=metrics,
                    frames_per_batch=args.episodes * 20,
                )
                for name, value in out["mean"].items():
                    per_seed[method][name].append(value)
    wish = WISH_METRIC[mode]
    sign = -1.0 if wish == "undesired_steps" else 1.0
    baselines = ("rudder", "morl", "static")
    sac_wish, best = per_seed["sac"][wish], max(baselines, key=lambda m: sign * sum(per_seed[m][wish]))
    gap = [
        (d - s) / (b - s) if b != s else float("nan")
        for d, s, b in zip(per_seed["dynamic"][wish], sac_wish, per_seed[best][wish])
    ]
    kept = [retention(d, s) for d, s in zip(per_seed["dynamic"]["score"], per_seed["sac"]["score"])]
    return {
        "mode": mode,
        "settings": settings.fusion_settings(),
        "measured": settings.measured,
        "intent_seconds": intent_seconds,
        "per_seed": per_seed,
        "wish_metric": wish,
        "best_baseline": best,
        "retention": interval(kept),
        "gap_closed": interval(gap),
    }


def print_table(result: dict, seeds: int, episodes: int) -> None:
    print(f"\n## {result['mode']} ({seeds} seeds x {episodes} episodes, mean [95 % t-interval over seeds])")
    names = ["score", "reached", "desired_steps", "undesired_steps", "wish_score"]
    print("| method | " + " | ".join(names) + " |")
    print("|---" * (len(names) + 1) + "|")
    for method, values in result["per_seed"].items():
        cells = []
        for name in names:
            mean, low, high = interval(values[name])
            cells.append(f"{mean:.3f} [{low:.3f}, {high:.3f}]")
        print(f"| {method} | " + " | ".join(cells) + " |")
    r, g = result["retention"], result["gap_closed"]
    print(
        f"dynamic: retention {r[0]:.3f} [{r[1]:.3f}, {r[2]:.3f}]; gap to {result['best_baseline']} on "
        f"{result['wish_metric']} closed {g[0]:.3f} [{g[1]:.3f}, {g[2]:.3f}]"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--modes", nargs="+", default=list(WISH_METRIC), choices=list(WISH_METRIC))
    parser.add_argument("--seeds", nargs="+", type=int, default=list(range(100, 110)))
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--run-dir", type=Path, default=Path("runs/continuous_navigation"))
    parser.add_argument("--frames", type=int, default=10_000)
    parser.add_argument("--task-seed", type=int, default=0)
    parser.add_argument("--intent-updates", type=int, default=1500)
    parser.add_argument("--intent-seed", type=int, default=0)
    parser.add_argument("--morl-alpha", type=float, default=0.5)
    parser.add_argument("--morl-updates", type=int, default=6000)
    args = parser.parse_args()
    if min(args.episodes, args.frames, args.intent_updates, args.morl_updates) < 1:
        raise SystemExit("--episodes, --frames, --intent-updates and --morl-updates must be >= 1.")
    if not 0.0 <= args.morl_alpha <= 1.0:
        raise SystemExit(f"--morl-alpha must lie in [0, 1], got {args.morl_alpha}.")
    args.run_dir.mkdir(parents=True, exist_ok=True)
    started = time.time()
    sac, storage = task_policy(args.run_dir, args.frames, args.task_seed)
    results = []
    for mode in args.modes:
        results.append(evaluate_mode(mode, sac, storage, args))
        print_table(results[-1], len(args.seeds), args.episodes)
    path = args.run_dir / "results.json"
    path.write_text(json.dumps({"args": {k: str(v) for k, v in vars(args).items()}, "results": results}, indent=1))
    print(f"\n{path} written; {time.time() - started:.0f} s in all.")


if __name__ == "__main__":
    recipe_main(main)
