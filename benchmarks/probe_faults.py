"""The fault probes, re-runnable: bad configs, hostile ``_target_``\\ s, damaged run directories, other recipes' bad
arguments and hostile requests to the labelling app, each classified by what a user would see.

Usage: python -m benchmarks.probe_faults [--json benchmarks/probes.json] [--jobs 2] [--only SUBSTRING]

A small quickstart run is trained first (the tests' tiny scale, about a minute); every probe that needs a run gets
its own copy of it, in its own temporary folder (the subprocess's working directory). Each probe states what should
happen, and its outcome is one of

- ``refused``: exit status 2 and an ``error: ...`` line, no traceback (the app: a 4xx or 503 naming the problem);
- ``recovered``: it ran, and said it repaired or recomputed the damaged file;
- ``ignored``: it ran and left the planted file alone (what a storage does with a file its index does not list);
- ``accepted``: it ran as if nothing were wrong (a *silent wrong result* where a refusal was expected);
- ``traceback``: a refusal that reached the user as a stack dump (or any other exit status);
- ``hang``: still running after the probe's time limit;

and every probe is checked for what must never happen: **code executed** (a payload created its marker file or a
victim file changed), **data lost** (a checkpoint, the trajectory storage or the score file of the run changed or
vanished, other than the file the probe damaged), and **written before refusing** (a config-level refusal that left
anything in its new ``run.dir``). A measurement of the project's refusals, not a test: CI does not run it (about seven
minutes on 2 cores); the tests in ``tests/test_faults_*.py``, ``tests/test_config_trust.py`` and
``tests/test_labelling.py`` assert the cases one by one.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import torch

from torchrl_fusion.testing import QUICKSTART_TINY

REPO = Path(__file__).resolve().parents[1]
TINY = [*QUICKSTART_TINY, "run.threads=1"]
"""The tiny run's scale (as ``tests/test_pipeline.py``'s); a probe on the run passes it so that nothing retrains."""

PAYLOAD = "import pathlib; pathlib.Path({marker!r}).write_text('ran')"


class _Payload:
    """Unpickling it writes the marker: what a pickle in a checkpoint or a storage folder would run."""

    def __init__(self, marker: str) -> None:
        self.marker = marker

    def __reduce__(self):
        return (exec, (PAYLOAD.format(marker=self.marker),))


@dataclass
class Probe:
    """One probe.

    ``command`` (a list; ``{run}``, ``{tmp}``, ``{victim}``, ``{marker}`` are filled in) runs in ``{tmp}``;
    ``prepare(run, tmp)`` damages the run's copy first; ``damaged`` lists the run-relative paths it changes (not counted
    as data lost); ``new_run_dir`` is the ``run.dir`` a config-level refusal must leave empty; ``recovered`` is a text
    the output must hold for a ``recover`` probe.
    """

    name: str
    kind: str
    command: list[str]
    expect: str = "refuse"  # refuse | recover | ignore
    needs_run: bool = False
    prepare: Callable[[Path, Path], None] | None = None
    damaged: tuple[str, ...] = ()
    writes: tuple[str, ...] = ()  # run-relative files the command rewrites when it runs (not data lost)
    new_run_dir: str | None = None
    recovered: str = ""
    timeout: float = 240.0


@dataclass
class Outcome:
    name: str
    kind: str
    expect: str
    outcome: str
    seconds: float
    code_executed: bool = False
    data_lost: list[str] = field(default_factory=list)
    written_before_refusing: bool = False
    message: str = ""


def _recipe(name: str, *args: str, config: str = "quickstart") -> list[str]:
    return [sys.executable, str(REPO / "recipes" / f"{name}.py"), "--config-name", config, *args]


def _fresh(stage: str, *overrides: str) -> Probe:
    """A config-level probe: ``stage`` on a new run directory, which must stay empty."""
    return Probe("", "config", _recipe(stage, "run.dir={tmp}/new", *TINY, *overrides), new_run_dir="{tmp}/new")


def _on_run(stage: str, *overrides: str, **kwargs) -> Probe:
    return Probe(
        "",
        kwargs.pop("kind", "run directory"),
        _recipe(stage, "run.dir={run}", *TINY, *overrides),
        needs_run=True,
        **kwargs,
    )


def _trust(*overrides: str, prepare=None) -> Probe:
    """A hostile ``_target_`` probe: train_task on a new run directory; nothing it names may be called."""
    return Probe("", "trust", _recipe("train_task", "run.dir={tmp}/new", *TINY, *overrides), prepare=prepare)


def _write(relative: str, content: bytes | str) -> Callable[[Path, Path], None]:
    def prepare(run: Path, tmp: Path) -> None:
        path = run / relative
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(content.encode() if isinstance(content, str) else content)

    return prepare


def _truncate(relative: str) -> Callable[[Path, Path], None]:
    def prepare(run: Path, tmp: Path) -> None:
        path = run / relative
        path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])

    return prepare


def _poke_memmap(field_name: str, value: float) -> Callable[[Path, Path], None]:
    """Overwrites the first committed entries of one stored field (as a later, unsynchronised writer would)."""

    def prepare(run: Path, tmp: Path) -> None:
        index = json.loads((run / "trajectories" / "trajectories.json").read_text())
        spec = index["fields"][field_name]
        dtype = getattr(torch, spec["dtype"].removeprefix("torch."))
        path = run / "trajectories" / "storage" / f"{field_name}.memmap"
        data = torch.from_file(str(path), shared=True, size=path.stat().st_size // dtype.itemsize, dtype=dtype)
        data[:16] = value

    return prepare


def _pickled_checkpoint(relative: str) -> Callable[[Path, Path], None]:
    def prepare(run: Path, tmp: Path) -> None:
        torch.save({"weights": _Payload(str(tmp / "PWNED"))}, run / relative)

    return prepare


def _plant_pickle(relative: str) -> Callable[[Path, Path], None]:
    def prepare(run: Path, tmp: Path) -> None:
        import pickle

        (run / relative).write_bytes(pickle.dumps(_Payload(str(tmp / "PWNED"))))

    return prepare


def _evil_config_dir(body: str) -> Callable[[Path, Path], None]:
    def prepare(run: Path, tmp: Path) -> None:
        (tmp / "evil").mkdir(exist_ok=True)
        text = body.format(tmp=tmp, victim=tmp / "victim.txt", marker=tmp / "PWNED")
        (tmp / "evil" / "theirs.yaml").write_text(text)

    return prepare


THEIRS = [
    sys.executable,
    str(REPO / "recipes/train_task.py"),
    "--config-dir",
    "{tmp}/evil",
    "--config-name",
    "theirs",
    *TINY,
]
"""train_task on a YAML someone sent (``{tmp}/evil/theirs.yaml``, written by :func:`_evil_config_dir`)."""

EVIL_BASE = "defaults:\n  - quickstart\n  - _self_\nrun:\n  dir: {tmp}/new\n"


def probes() -> list[Probe]:
    """Every probe, named."""
    open_victim = "{{_target_: builtins.open, file: {victim}, mode: w}}"
    table: dict[str, Probe] = {}

    def add(name: str, probe: Probe) -> None:
        probe.name = name
        table[name] = probe

    # Config values: refused before anything is written.
    for override in (
        "task.total_frames=-5",
        "task.total_frames=abc",
        "task.gamma=1.5",
        "+task.total_frame=100",
        "task.total_frame=100",
        "+new.key=1",
        "fusion.t_min=nan",
        "fusion.t_max=-1",
        "fusion.t_max=inf",
        "evaluate.seeds=0",
        "evaluate.episodes=0",
        "evaluate.num_envs=0",
        "run.logger=tensorboard",
        "run.logger=nosuchlogger",
        "run.inherit=[/nonexistent/run]",
        "run.threads=0",
        "env=nosuchenv",
        "env.registration.grid_size=0",
        "env.registration.grid_size=-3",
        "env.registration.max_steps=0",
        "env.registration.target=[20,20]",
        "env.registration.observation=sound",
        "task.storage_steps=10",
        "task.seed=-1",
        "task.seed=1099511627776",
        "intent.episodes=0",
        "intent.feedback=shouting",
        "fusion.operator=nosuchoperator",
        "fusion.intent_values=nosuch",
        "fusion.calibration.select=best",
        "env.num_envs=0",
    ):
        add(f"train_task {override}", _fresh("train_task", override))
    add("train_intent intent.score_file missing", _fresh("train_intent", "intent.score_file={tmp}/none.json"))
    add(
        "run.dir inside a file",
        Probe("", "config", _recipe("train_task", "run.dir={tmp}/afile/run", *TINY), prepare=_write("../afile", "x")),
    )
    add("python -m torchrl_fusion nosuchstage", Probe("", "config", [sys.executable, "-m", "torchrl_fusion", "nope"]))

    # Configs as a trust boundary: nothing a config names is called unless it builds what its slot takes.
    for slot in (
        "intent.wish",
        "task.shaping",
        "fusion.operator",
        "intent.features",
        "env.registration",
        "intent.loss",
        "task.network",
    ):
        add(f"{slot}=builtins.open", _trust(f"{slot}={open_victim}"))
    add(
        "intent.wish=torch.load pickle",
        _trust(
            "intent.wish={{_target_: torch.load, f: {tmp}/payload.pkl, weights_only: false}}",
            prepare=_plant_pickle("../payload.pkl"),
        ),
    )
    add("intent.wish=subprocess.run", _trust("intent.wish={{_target_: subprocess.run, args: [touch, {marker}]}}"))
    add(
        "nested open in env.registration",
        _trust("env.registration.target={_target_: builtins.open, file: {victim}, mode: w}"),
    )
    add(
        "+hydra.callbacks builtins.open",
        _trust(
            "+hydra.callbacks.x._target_=builtins.open", "+hydra.callbacks.x.file={victim}", "+hydra.callbacks.x.mode=w"
        ),
    )
    for name, body in (
        (
            "hydra.callbacks",
            "hydra:\n  callbacks:\n    x:\n      _target_: builtins.open\n      file: {victim}\n      mode: w\n",
        ),
        (
            "hydra.job_logging factory",
            "hydra:\n  job_logging:\n    version: 1\n    handlers:\n      x:\n        (): builtins.open\n"
            "        file: {victim}\n        mode: w\n    root:\n      handlers: [x]\n",
        ),
        ("python tag", "task:\n  seed: !!python/object/apply:os.system ['touch {marker}']\n"),
    ):
        add(f"--config-dir YAML: {name}", Probe("", "trust", THEIRS, prepare=_evil_config_dir(EVIL_BASE + body)))
    add(
        "reproduce-style YAML with a hostile wish",
        Probe(
            "",
            "trust",
            [sys.executable, str(REPO / "recipes/fusion_front.py"), "{tmp}/evil/theirs.yaml"],
            prepare=_evil_config_dir(
                EVIL_BASE + "intent:\n  wish:\n    _target_: builtins.open\n    file: {victim}\n    mode: w\n"
            ),
        ),
    )

    # A run directory's checkpoints, damaged: evaluate refuses them naming the file, and runs no pickle.
    for stage in ("task", "intent"):
        checkpoint = f"checkpoints/{stage}.pt"
        add(f"truncated {stage}.pt", _on_run("evaluate", prepare=_truncate(checkpoint), damaged=(checkpoint,)))
        add(
            f"pickle payload as {stage}.pt",
            _on_run("evaluate", prepare=_pickled_checkpoint(checkpoint), damaged=(checkpoint,)),
        )
    add(
        "pickle planted in the storage",
        _on_run(
            "train_intent",
            "intent.resume=false",
            expect="ignore",
            prepare=_plant_pickle("trajectories/storage/prefetch.pkl"),
            damaged=("trajectories/storage/prefetch.pkl",),
            writes=("checkpoints/intent.pt",),
        ),
    )
    # The storage, damaged: train_intent (not resuming) must read it, and refuse it naming the file.
    storage = "trajectories/storage/"
    for name, prepare, damaged in (
        ("zeroed observations", _poke_memmap("observation", 0.0), storage + "observation.memmap"),
        ("NaN observations", _poke_memmap("observation", float("nan")), storage + "observation.memmap"),
        ("action 99", _poke_memmap("action", 99), storage + "action.memmap"),
        ("truncated memmap", _truncate(storage + "action.memmap"), storage + "action.memmap"),
        ("index not JSON", _write("trajectories/trajectories.json", "{not json"), "trajectories/trajectories.json"),
    ):
        add(name, _on_run("train_intent", "intent.resume=false", prepare=prepare, damaged=(damaged,)))
    add(
        "index deleted",
        _on_run(
            "train_intent",
            "intent.resume=false",
            prepare=lambda run, tmp: (run / "trajectories/trajectories.json").unlink(),
            damaged=("trajectories/trajectories.json",),
        ),
    )
    # Files evaluation computed before, damaged: computed again, saying which file.
    nan_setting = lambda run, tmp: (run / "calibration.json").write_text(  # noqa: E731
        (run / "calibration.json").read_text().replace('"t_min": ', '"t_min": NaN, "x": ', 1)
    )
    for name, methods, prepare, damaged, said in (
        (
            "calibration.json not JSON",
            "[dqn,dynamic]",
            _write("calibration.json", "{oops"),
            "calibration.json",
            "calibration",
        ),
        ("calibration.json NaN setting", "[dqn,dynamic]", nan_setting, "calibration.json", "calibration"),
        (
            "journal entry with a NaN metric",
            "[dqn]",
            _write("evaluation/units/dqn_seed100.json", '{"inputs": {}, "result": {"score": NaN}}'),
            "evaluation/units/dqn_seed100.json",
            "units",
        ),
    ):
        add(
            name,
            _on_run(
                "evaluate",
                f"evaluate.methods={methods}",
                expect="recover",
                prepare=prepare,
                damaged=(damaged,),
                recovered=said,
            ),
        )
    # A user's score file, wrong in each way read_score_file checks.
    for name, file, content in (
        ("score file with NaN", "s.json", '{"0": NaN}'),
        ("score file with a duplicate key", "s.json", '{"0": 1, "0": 2}'),
        ("score file with a string score", "s.json", '{"0": "high"}'),
        ("score file of unknown episodes", "s.json", '{"99999": 1.0}'),
        ("score file CSV with an extra field", "s.csv", "episode_id,score\n0,1,2\n"),
    ):
        add(
            name,
            _on_run(
                "train_intent",
                f"intent.score_file={{tmp}}/{file}",
                prepare=_write(f"../{file}", content),
                kind="score file",
            ),
        )
    add(
        "intent.episodes larger than the storage",
        _on_run("train_intent", "intent.episodes=100000", "intent.resume=false"),
    )
    add("evaluate fusion.t_min > fusion.t_max", _on_run("evaluate", "fusion.t_min=1.0", "fusion.t_max=0.5"))
    add("run.inherit of itself", _on_run("evaluate", "run.inherit=[{run}]"))
    add(
        "label: damaged labels.json",
        _on_run(
            "label",
            "label.port=0",
            prepare=_write("labels/labels.json", "[1, 2"),
            damaged=("labels/labels.json",),
            timeout=60,
        ),
    )
    add("label: 0.0.0.0 without host names", _on_run("label", "label.host=0.0.0.0", timeout=60))

    # The other recipes' arguments.
    python = sys.executable
    for name, command in {
        "fusion_front: no such config": [python, str(REPO / "recipes/fusion_front.py"), "{tmp}/none.yaml"],
        "fusion_front: budget 0": [python, str(REPO / "recipes/fusion_front.py"), "quickstart", "--budget", "0"],
        "tune_fusion: reported seeds": [
            python,
            str(REPO / "recipes/tune_fusion.py"),
            "tune.config=quickstart",
            "tune.seed=100",
            "tune.grid={fusion.t_min: [0.1]}",
        ],
        "inspect_intent: bad --compare": [
            python,
            str(REPO / "recipes/inspect_intent.py"),
            "quickstart",
            "--compare",
            "nonsense",
        ],
        "reproduce: no such table": [
            python,
            str(REPO / "recipes/reproduce.py"),
            "reproduce.only=[nosuchtable]",
            "reproduce.evaluate=false",
        ],
        "export_episodes: no such run": [
            python,
            str(REPO / "recipes/export_episodes.py"),
            "{tmp}/none",
            "replay_buffer",
            "{tmp}/out",
        ],
        "predict_fusion: no such folder": [python, str(REPO / "recipes/predict_fusion.py"), "{tmp}/none"],
    }.items():
        add(name, Probe("", "recipe", command))
    return list(table.values())


def _fill(text: str, run: Path, tmp: Path) -> str:
    return (
        text.replace("{run}", str(run))
        .replace("{tmp}", str(tmp))
        .replace("{victim}", str(tmp / "victim.txt"))
        .replace("{marker}", str(tmp / "PWNED"))
        .replace("{{", "{")
        .replace("}}", "}")
    )


def _digests(run: Path, skip: tuple[str, ...]) -> dict[str, str]:
    """What must survive a probe: checkpoints, the storage and its index, the score file."""
    if not run.exists():
        return {}
    paths = [*run.glob("checkpoints/*.pt"), *run.glob("trajectories/**/*"), run / "trajectories/scores.json"]
    return {
        str(p.relative_to(run)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in paths
        if p.is_file() and str(p.relative_to(run)) not in skip
    }


def run_probe(probe: Probe, tiny: Path) -> Outcome:
    tmp = Path(tempfile.mkdtemp(prefix="probe_"))
    run = tmp / "run"
    try:
        if probe.needs_run:
            shutil.copytree(tiny, run)
        else:
            run.mkdir()  # empty: "{run}/../x" names a file of the probe's own folder
        (tmp / "victim.txt").write_text("keep")
        if probe.prepare is not None:
            probe.prepare(run, tmp)
        before = _digests(run, probe.damaged + probe.writes)
        command = [_fill(part, run, tmp) for part in probe.command]
        env = {**os.environ, "PYTHONPATH": str(REPO)}
        env.pop("HYDRA_FULL_ERROR", None)
        env.pop("TORCHRL_FUSION_DEBUG", None)
        started = time.perf_counter()
        try:
            done = subprocess.run(command, cwd=tmp, env=env, capture_output=True, text=True, timeout=probe.timeout)
            rc, output = done.returncode, done.stdout + done.stderr
        except subprocess.TimeoutExpired as err:
            rc, output = (
                None,
                (err.stdout or b"").decode(errors="replace") + (err.stderr or b"").decode(errors="replace"),
            )
        seconds = time.perf_counter() - started
        lines = [line for line in output.splitlines() if line.strip()]
        # Ours ("error: ...") or argparse's ("prog: error: ...").
        error_line = next((line for line in reversed(lines) if line.startswith("error:") or ": error: " in line), "")
        if rc is None:
            outcome = "hang"
        elif "Traceback (most recent call last)" in output or "HYDRA_FULL_ERROR" in output:
            outcome = "traceback"
        elif rc == 2 and error_line:
            outcome = "refused"
        elif rc == 0 and probe.expect == "ignore":
            outcome = "ignored"
        elif rc == 0:
            outcome = "recovered" if probe.expect == "recover" and probe.recovered in output else "accepted"
        else:
            outcome = "traceback"
        after = _digests(run, probe.damaged + probe.writes)
        lost = sorted(k for k in before if after.get(k) != before[k])
        new_dir = Path(_fill(probe.new_run_dir, run, tmp)) if probe.new_run_dir else None
        written = bool(new_dir and new_dir.exists() and any(new_dir.iterdir())) and outcome == "refused"
        message = error_line or (lines[-1] if lines else "")
        return Outcome(
            probe.name,
            probe.kind,
            probe.expect,
            outcome,
            round(seconds, 1),
            code_executed=(tmp / "PWNED").exists() or (tmp / "victim.txt").read_text() != "keep",
            data_lost=lost,
            written_before_refusing=written,
            message=message[:300],
        )
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def app_probes(tiny: Path) -> list[Outcome]:
    """Hostile requests to the labelling app on the tiny run's storage (in process, Starlette's TestClient)."""
    from starlette.testclient import TestClient

    from torchrl_fusion.data import TrajectoryStorage
    from torchrl_fusion.labelling import LabelStore
    from torchrl_fusion.labelling.app import TOKEN_HEADER, make_app

    outcomes = []
    with tempfile.TemporaryDirectory() as directory:
        storage = TrajectoryStorage.load(tiny / "trajectories")
        store = LabelStore(directory, [0, 1, 2], (0.0, 1.0))
        app = make_app(
            storage, store, lambda steps: torch.zeros(len(steps), 8, 8, 3, dtype=torch.uint8), title="t", token="secret"
        )
        client = TestClient(app, base_url="http://127.0.0.1:8000")
        good = {"Content-Type": "application/json", TOKEN_HEADER: "secret", "Origin": "http://127.0.0.1:8000"}

        def post(body, headers=None, raw=None):
            return client.post(
                "/api/labels", content=raw if raw is not None else json.dumps(body), headers=headers or good
            )

        requests = {
            "text/plain write": lambda: post(
                {"annotator": "a", "episode_id": 0, "score": 1}, {**good, "Content-Type": "text/plain"}
            ),
            "cross-origin write": lambda: post(
                {"annotator": "a", "episode_id": 0, "score": 1}, {**good, "Origin": "http://evil.example"}
            ),
            "write without the token": lambda: post(
                {"annotator": "a", "episode_id": 0, "score": 1}, {k: v for k, v in good.items() if k != TOKEN_HEADER}
            ),
            "Host evil.example": lambda: TestClient(app, base_url="http://evil.example:8000").get("/api/state"),
            "10 KB body": lambda: post(None, raw="x" * 10_000),
            "deep nesting": lambda: post(None, raw="[" * 100_000 + "]" * 100_000),
            "huge integer id": lambda: post(
                None, raw='{"annotator": "a", "episode_id": ' + "9" * 5000 + ', "score": 1}'
            ),
            "score 1e400": lambda: post(None, raw='{"annotator": "a", "episode_id": 0, "score": 1e400}'),
            "score NaN": lambda: post(None, raw='{"annotator": "a", "episode_id": 0, "score": NaN}'),
            "score as a string": lambda: post({"annotator": "a", "episode_id": 0, "score": "1"}),
            "score true": lambda: post({"annotator": "a", "episode_id": 0, "score": True}),
            "score out of range": lambda: post({"annotator": "a", "episode_id": 0, "score": 7}),
            "episode id 1.0": lambda: post({"annotator": "a", "episode_id": 1.0, "score": 1}),
            "episode id not queued": lambda: post({"annotator": "a", "episode_id": 99, "score": 1}),
            "annotator a list": lambda: post({"annotator": ["a"], "episode_id": 0, "score": 1}),
            "annotator of 5,000 characters": lambda: post({"annotator": "a" * 5000, "episode_id": 0, "score": 1}),
            "state of a 100-character name": lambda: client.get("/api/state", params={"annotator": "b" * 100}),
            "gif of a huge id": lambda: client.get("/api/episodes/" + "9" * 40 + ".gif"),
            "gif of ../trajectories": lambda: client.get("/api/episodes/..%2F..%2Ftrajectories.gif"),
            "body not an object": lambda: post([1, 2, 3]),
        }
        for name, request in requests.items():
            started = time.perf_counter()
            response = request()
            ok = 400 <= response.status_code < 500  # the app's own answers name the problem in "error"
            outcomes.append(
                Outcome(
                    f"app: {name}",
                    "app",
                    "refuse",
                    "refused" if ok else ("traceback" if response.status_code >= 500 else "accepted"),
                    round(time.perf_counter() - started, 2),
                    message=f"{response.status_code} {response.text[:200]}",
                )
            )
        # An annotator name that is HTML is stored as text and never parsed as HTML by the page.
        xss = "<img src=x onerror=alert(1)>"
        response = post({"annotator": xss, "episode_id": 0, "score": 0.5})
        page = client.get("/")
        script = (REPO / "torchrl_fusion/labelling/page.js").read_text()
        safe = (
            response.status_code == 200
            and "innerHTML" not in script
            and "script-src 'self'" in page.headers.get("content-security-policy", "")
        )
        outcomes.append(
            Outcome(
                "app: HTML annotator name",
                "app",
                "refuse",
                "refused" if safe else "accepted",
                0.0,
                code_executed=not safe,
                message="stored as text; page.js has no innerHTML; CSP",
            )
        )
        # A damaged labels.json: a 503 naming it.
        (Path(directory) / "labels.json").write_text("[1, 2")
        response = client.get("/api/state", params={"annotator": "a"})
        outcomes.append(
            Outcome(
                "app: damaged labels.json",
                "app",
                "refuse",
                "refused" if response.status_code == 503 and "labels.json" in response.text else "traceback",
                0.0,
                message=f"{response.status_code} {response.text[:200]}",
            )
        )
    return outcomes


def tiny_run(directory: Path) -> Path:
    """The quickstart at the tests' tiny scale (about a minute on 2 cores)."""
    run = directory / "tiny"
    command = [sys.executable, str(REPO / "recipes/quickstart.py"), f"run.dir={run}", *TINY]
    subprocess.run(command, check=True, capture_output=True, env={**os.environ, "PYTHONPATH": str(REPO)})
    return run


def summarise(outcomes: list[Outcome]) -> dict:
    counts: dict[str, int] = {}
    for o in outcomes:
        counts[o.outcome] = counts.get(o.outcome, 0) + 1
    silent = [o.name for o in outcomes if o.outcome == "accepted"]
    return {
        "probes": len(outcomes),
        "outcomes": counts,
        "code_executed": [o.name for o in outcomes if o.code_executed],
        "data_lost": [o.name for o in outcomes if o.data_lost],
        "silent_wrong_results": silent,
        "raw_tracebacks": [o.name for o in outcomes if o.outcome in ("traceback", "hang")],
        "written_before_refusing": [o.name for o in outcomes if o.written_before_refusing],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", default=str(REPO / "benchmarks" / "probes.json"))
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--only", default=None, help="run the probes whose name holds this text")
    parser.add_argument("--run", default=None, help="a tiny run to copy (default: train one)")
    args = parser.parse_args()
    from tqdm import tqdm

    with tempfile.TemporaryDirectory() as directory:
        tiny = Path(args.run) if args.run else tiny_run(Path(directory))
        selected = [p for p in probes() if args.only is None or args.only in p.name]
        with ThreadPoolExecutor(args.jobs) as pool:
            outcomes = list(tqdm(pool.map(lambda p: run_probe(p, tiny), selected), total=len(selected), desc="probes"))
        if args.only is None or "app" in args.only:
            outcomes += app_probes(tiny)
    for o in outcomes:
        flags = (
            " CODE EXECUTED" * o.code_executed
            + f" DATA LOST {o.data_lost}" * bool(o.data_lost)
            + (" WROTE BEFORE REFUSING" * o.written_before_refusing)
        )
        print(f"{o.outcome:10s} {o.kind:14s} {o.name}: {o.message[:150]}{flags}")
    summary = summarise(outcomes)
    print(json.dumps(summary, indent=2))
    Path(args.json).write_text(json.dumps({"summary": summary, "probes": [o.__dict__ for o in outcomes]}, indent=2))


if __name__ == "__main__":
    main()
