"""Recipe `inspect_intent`: what a run's intent model and task policy prefer along its stored episodes.

Usage: python recipes/inspect_intent.py CONFIG [--episodes 400] [--seed 0] [--group-by KEY] [--above KEY=VALUE]
                                        [--event KEY --within K --compare A,B [--where KEY=VALUE]] [--out FILE.json]

CONFIG is a run's YAML (e.g. ``results/highway_table4/preference.yaml``). Stored episodes are replayed through the
task policy and the intent model (:func:`~torchrl_fusion.calibration.stored_action_values`: the stored actions
advance the intent model's state, as in training), with no environment step. Prints markdown tables:

- the greedy action shares of the intent model (the RUDDER baseline's ``argmax Q′``), of the task policy (DQN's
  ``argmax Q``) and of the stored actions, over all valid steps and per value of ``--group-by`` (a per-step stored
  integer key, e.g. Highway's ``lane``), and on the steps where a stored per-step value is above ``--above``'s
  threshold against the others (e.g. ``speed=25``; with ``--compare``, the action gaps there too);
- with ``--event``: the action gaps ``Q′(A) − Q′(B)`` and ``Q(A) − Q(B)`` on the steps after which the event (a
  per-step boolean key under ``next``, e.g. ``crashed``) happens within ``--within`` steps, against all other
  steps (restricted to ``--where``): whether each model tells a dangerous step from a safe one.

Nothing is written but ``--out`` (the same numbers as JSON). Runs in seconds on a CPU.
"""

import argparse
import json
from pathlib import Path

import torch

from torchrl_fusion.calibration import stored_action_values
from torchrl_fusion.pipeline import load_config
from torchrl_fusion.pipeline.cli import recipe_main
from torchrl_fusion.pipeline.fusion_settings import intent_window
from torchrl_fusion.pipeline.intent import load_intent_model
from torchrl_fusion.pipeline.run import RunDirectory
from torchrl_fusion.pipeline.task import load_task_actor


def _shares(actions: torch.Tensor, num_actions: int) -> list[float]:
    """Percent of ``actions`` that are each action."""
    counts = torch.bincount(actions, minlength=num_actions).float()
    return [round(100 * float(c) / max(1, actions.numel()), 2) for c in counts]


def _gap_table(q_intent: torch.Tensor, q_task: torch.Tensor, a: int, b: int, rows) -> list[dict]:
    """Prints the mean gaps ``Q′(a) − Q′(b)`` and ``Q(a) − Q(b)`` on each ``(name, step mask)`` row; returns them."""
    print(f"| steps | n | Q′(a{a}) − Q′(a{b}) | Q(a{a}) − Q(a{b}) |\n|---|---|---|---|")
    report = []
    for name, mask in rows:
        gap_intent = (q_intent[..., a] - q_intent[..., b])[mask].mean()
        gap_task = (q_task[..., a] - q_task[..., b])[mask].mean()
        print(f"| {name} | {int(mask.sum())} | {gap_intent:+.4f} | {gap_task:+.4f} |")
        report.append({"steps": name, "n": int(mask.sum()), "intent": float(gap_intent), "task": float(gap_task)})
    return report


def _key(name: str):
    return tuple(name.split(".")) if "." in name else name


def main() -> None:
    parser = argparse.ArgumentParser(prog="recipes/inspect_intent.py", description=__doc__.splitlines()[0])
    parser.add_argument("config", type=Path, help="a run's YAML config (its checkpoints and storage are read)")
    parser.add_argument("--episodes", type=int, default=400, help="stored episodes to replay (default 400)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the draw of stored episodes")
    parser.add_argument("--group-by", help="a stored per-step integer key to split the greedy shares by")
    parser.add_argument("--above", default="", metavar="KEY=VALUE", help="split the steps on a stored value > VALUE")
    parser.add_argument("--event", help="a stored per-step boolean key under 'next' (e.g. crashed)")
    parser.add_argument("--within", type=int, default=3, help="steps ahead the event counts (default 3)")
    parser.add_argument("--compare", default="", metavar="A,B", help="the two actions whose gap is compared")
    parser.add_argument("--where", default="", metavar="KEY=VALUE", help="restrict the event table to these steps")
    parser.add_argument("--set", nargs="*", default=[], metavar="SECTION.KEY=VALUE", help="config overrides")
    parser.add_argument("--out", type=Path, help="write the tables as JSON here")
    args = parser.parse_args()

    if args.event and not args.compare:
        raise SystemExit("--event needs --compare A,B (the two actions whose values are compared).")
    above_key, _, threshold = args.above.partition("=")
    if args.above:
        try:
            threshold = float(threshold)
        except ValueError:
            raise SystemExit(
                f"--above takes KEY=VALUE with a number VALUE (e.g. speed=25); got {args.above!r}."
            ) from None
    if (
        args.compare
        and not all(part.strip().isdigit() for part in args.compare.split(","))
        or (args.compare and len(args.compare.split(",")) != 2)
    ):
        raise SystemExit(f"--compare takes two action indices A,B (e.g. 3,1); got {args.compare!r}.")
    config = load_config(args.config, args.set)
    storage = RunDirectory(config).open_trajectories()
    episodes = storage.sample_episodes(
        min(args.episodes, len(storage)), generator=torch.Generator().manual_seed(args.seed)
    )
    q_task, q_intent, legal, valid = stored_action_values(
        episodes, load_task_actor(config).module[0], load_intent_model(config), window=intent_window(config)
    )
    num_actions = q_task.shape[-1]
    greedy_intent = q_intent.masked_fill(~legal, -torch.inf).argmax(-1)
    greedy_task = q_task.masked_fill(~legal, -torch.inf).argmax(-1)
    stored = episodes.get("action").reshape(valid.shape)
    header = " | ".join(f"a{a}" for a in range(num_actions))
    print(f"{int(valid.sum())} steps of {episodes.shape[0]} stored episodes ({args.config}); action shares in %\n")
    print(f"| steps | who | {header} |\n|---|---|" + "---|" * num_actions)
    groups = [("all", valid)]
    if args.group_by:
        values = episodes.get(_key(args.group_by)).reshape(valid.shape)
        groups += [(f"{args.group_by} = {v}", valid & (values == v)) for v in values[valid].unique().tolist()]
    splits = []
    if args.above:
        values = episodes.get(_key(above_key)).reshape(valid.shape)
        splits = [(f"{above_key} > {threshold:g}", valid & (values > threshold))]
        splits.append((f"{above_key} ≤ {threshold:g}", valid & ~splits[0][1]))
        groups += splits
    report = {"steps": int(valid.sum()), "episodes": episodes.shape[0], "shares": [], "gaps": []}
    for name, where in groups:
        for who, actions in (("intent argmax Q′", greedy_intent), ("task argmax Q", greedy_task), ("stored", stored)):
            shares = _shares(actions[where], num_actions)
            report["shares"].append({"steps": name, "n": int(where.sum()), "who": who, "percent": shares})
            print(f"| {name} ({int(where.sum())}) | {who} | {' | '.join(f'{x:.1f}' for x in shares)} |")
    if args.compare:
        a, b = (int(x) for x in args.compare.split(","))
        if not (0 <= a < num_actions and 0 <= b < num_actions):
            raise SystemExit(f"--compare {args.compare}: actions are 0…{num_actions - 1} here.")
    if args.compare and splits:
        print(f"\nGaps on the steps split by {args.above}\n")
        report["gaps"] += _gap_table(q_intent, q_task, a, b, splits)
    if args.event:
        nested = _key(args.event)
        event = episodes.get(("next", *nested) if isinstance(nested, tuple) else ("next", nested))
        event = event.reshape(valid.shape) & valid
        soon = event.clone()
        for k in range(1, args.within):
            soon[:, :-k] |= event[:, k:]
        where = valid
        if args.where:
            key, _, value = args.where.partition("=")
            where = where & (episodes.get(_key(key)).reshape(valid.shape) == int(value))
        print(f"\nGaps on steps {args.where or '(all)'}: the {args.event} event within {args.within} steps or not\n")
        rows = ((f"{args.event} follows", where & soon), ("otherwise", where & ~soon))
        report["gaps"] += _gap_table(q_intent, q_task, a, b, rows)
    if args.out:
        args.out.write_text(json.dumps(report, indent=2))


if __name__ == "__main__":
    recipe_main(main)
