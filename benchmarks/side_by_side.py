"""The fused actor's cost beyond its two networks, for this checkout and an earlier commit, side by side in one run.

Usage: python -m benchmarks.side_by_side REF [--rounds 5] [--batch 1] [--out benchmarks/side_by_side.json]

REF is checked out into a temporary git worktree (removed afterwards); each round runs the measurement once per
tree, alternating, each in its own process with that tree first on ``PYTHONPATH``, so that a burst of another job
falls on both. The measurement builds the actor from the public blocks only (``FusedActor``, ``IntentLSTM``, a
torchrl ``MLP``), with Highway's shapes (26 features, 5 one-hot actions, an action mask, dynamic ``T_ψ``), so the
same code runs against any commit that has them. Medians over the rounds; a measurement, not a test.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def measure(batch: int = 1, repeats: int = 15) -> dict:
    """One tree's figures: the fused actor, the task network and the intent step, each its fastest repeat."""
    import torch
    from tensordict import TensorDict
    from tensordict.nn import TensorDictModule
    from torchrl.data import OneHot
    from torchrl.modules import MLP

    import torchrl_fusion
    from torchrl_fusion.modules import FusedActor, IntentLSTM

    torch.set_num_threads(1)
    torch.manual_seed(0)
    task = TensorDictModule(
        MLP(in_features=26, out_features=5, num_cells=[256, 512, 512]), ["observation"], ["action_value"]
    )
    intent = IntentLSTM(26, 5, hidden_size=64, action_space=OneHot(5))
    actor = FusedActor(task, intent, task_temperature=0.6, action_space=OneHot(5))
    inputs = TensorDict(
        {
            "action_mask": torch.ones(batch, 5, dtype=torch.bool),
            "intent_temperature": torch.ones(batch, 1),
            "last_intent_value": torch.zeros(batch, 1),
            "intent_state": torch.zeros(batch, 64),
            "is_init": torch.zeros(batch, 1, dtype=torch.bool),
            "observation": torch.rand(batch, 26),
        },
        batch_size=[batch],
    )
    inner = 5 if batch >= 1024 else 200
    with torch.no_grad():
        with_task = task(inputs.copy())
        calls = {
            "full": lambda: actor(inputs.copy()),
            "task": lambda: task(inputs.copy()),
            "intent": lambda: intent(with_task.copy()),
        }
        for call in calls.values():  # warm-up
            for _ in range(20):
                call()
        best = dict.fromkeys(calls, float("inf"))
        for _ in range(repeats):
            for name, call in calls.items():  # interleaved: a burst lands on all three
                start = time.perf_counter()
                for _ in range(inner):
                    call()
                best[name] = min(best[name], (time.perf_counter() - start) / inner)
    networks = best["task"] + best["intent"]
    return {
        "package": str(Path(torchrl_fusion.__file__).parent),
        "full_us": 1e6 * best["full"],
        "networks_us": 1e6 * networks,
        "overhead_us": 1e6 * (best["full"] - networks),
    }


def _run_in(tree: Path, batch: int) -> dict:
    # This file runs by path (the earlier tree's benchmarks/ may lack it); only the tree under test is importable.
    code = (
        f"import json, runpy; measure = runpy.run_path({str(Path(__file__).resolve())!r})['measure']; "
        f"print(json.dumps(measure(batch={batch})))"
    )
    env = {**os.environ, "PYTHONPATH": str(tree)}
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=tree, env=env, capture_output=True, text=True, check=True
    ).stdout
    row = json.loads(out.strip().splitlines()[-1])
    if Path(row["package"]).resolve() != (tree / "torchrl_fusion").resolve():
        raise RuntimeError(f"measured {row['package']} instead of {tree}: another install shadows PYTHONPATH")
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("ref", help="the earlier commit (hash, tag or branch) to measure beside this checkout")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--batch", type=int, default=1)
    parser.add_argument("--out", default=str(Path(__file__).with_name("side_by_side.json")))
    args = parser.parse_args()
    commit = subprocess.run(
        ["git", "-C", str(REPO), "rev-parse", "--verify", f"{args.ref}^{{commit}}"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    with tempfile.TemporaryDirectory(prefix="side_by_side_") as scratch:
        earlier = Path(scratch) / "tree"
        subprocess.run(["git", "-C", str(REPO), "worktree", "add", "--detach", str(earlier), commit], check=True)
        try:
            rows = {"earlier": [], "this": []}
            for round_ in range(args.rounds):
                for name, tree in (("earlier", earlier), ("this", REPO)):
                    rows[name].append(_run_in(tree, args.batch))
                print(
                    f"round {round_ + 1}/{args.rounds}: overhead beyond the networks "
                    f"{rows['earlier'][-1]['overhead_us']:.0f} µs ({commit[:12]}) vs "
                    f"{rows['this'][-1]['overhead_us']:.0f} µs (this checkout)",
                    flush=True,
                )
        finally:
            subprocess.run(["git", "-C", str(REPO), "worktree", "remove", "--force", str(earlier)], check=False)
    medians = {
        name: {key: statistics.median(row[key] for row in runs) for key in ("full_us", "networks_us", "overhead_us")}
        for name, runs in rows.items()
    }
    ratio = medians["this"]["overhead_us"] / medians["earlier"]["overhead_us"]
    result = {
        "machine": {"platform": platform.platform(), "processor": platform.processor()},
        "earlier_commit": commit,
        "batch": args.batch,
        "rounds": args.rounds,
        "median": medians,
        "overhead_ratio": ratio,
        "runs": {name: [round(row["overhead_us"], 1) for row in runs] for name, runs in rows.items()},
    }
    Path(args.out).write_text(json.dumps(result, indent=2) + "\n")
    print(
        f"median overhead beyond the networks at batch {args.batch}: {medians['earlier']['overhead_us']:.0f} µs → "
        f"{medians['this']['overhead_us']:.0f} µs ({ratio:.2f}×); networks "
        f"{medians['earlier']['networks_us']:.0f} / {medians['this']['networks_us']:.0f} µs; written to {args.out}"
    )


if __name__ == "__main__":
    main()
