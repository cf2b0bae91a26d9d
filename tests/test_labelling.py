"""The labelling app: scores from people, written as they are given, checked, resumable, and read by train_intent."""

import json
import os
import shutil
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import torch
from starlette.testclient import TestClient

from torchrl_fusion.data import TrajectoryStorage, read_pair_file, read_score_file
from torchrl_fusion.envs import GridNavigationEnv
from torchrl_fusion.envs.registrations import grid, highway, pong
from torchrl_fusion.labelling import LabelStore, build_labelling, labelling_queue, pair_queue
from torchrl_fusion.labelling.app import MAX_BODY_BYTES, SECURITY_HEADERS, TOKEN_HEADER
from torchrl_fusion.labelling.labels import LabelsDamaged
from torchrl_fusion.pipeline import ConfigError, load_config, train_intent
from torchrl_fusion.pipeline.run import RunDirectory

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture()
def grid_run(tmp_path):
    storage = TrajectoryStorage(10_000, tmp_path / "run" / "trajectories")
    for seed in range(12):
        storage.extend(GridNavigationEnv(start=None, target=(0, 9), seed=seed).rollout(25))
    overrides = [f"run.dir={tmp_path / 'run'}", "intent.episodes=10", "intent.updates=5", "env.registration.start=null"]
    return load_config("quickstart", overrides), tmp_path / "run"


def test_every_built_in_env_draws_its_stored_steps():
    steps = GridNavigationEnv(seed=0).rollout(5)
    assert grid().render(steps).shape == (5, 240, 240, 3)
    from torchrl_fusion.envs import PongEnv

    pong_steps = PongEnv(batch_size=[], seed=0).rollout(4)
    pong_steps["observation"] = pong_steps["observation"] / torch.tensor((48.0, 7.2, 48.0, 64.0, 48.0, 36.0, 36.0))
    frames = pong().render(pong_steps)
    assert frames.shape == (4, 192, 256, 3) and frames.dtype == torch.uint8
    highway_steps = steps.empty()  # 26 kinematics values and the lane, as stored
    highway_steps.batch_size = torch.Size([3])
    highway_steps.set("observation", torch.zeros(3, 26))
    highway_steps.set("lane", torch.tensor([0, 1, 2]))
    assert highway().render(highway_steps).shape == (3, 96, 450, 3)


def _page_token(client) -> str:
    return __import__("re").search(r'name="labelling-token" content="([^"]+)"', client.get("/").text).group(1)


def _page_client(app) -> TestClient:
    """A client as the page is one: on the loopback Host, with the page's write token."""
    client = TestClient(app, base_url="http://127.0.0.1:8000")
    client.headers[TOKEN_HEADER] = _page_token(client)
    return client


def test_an_answer_is_undone_or_revised_and_skips_are_counted_apart(grid_run, tmp_path):
    config, _ = grid_run
    config = {**config, "run": {**config["run"], "dir": str(tmp_path / "run"), "inherit": [config["run"]["dir"]]}}
    app, store = build_labelling(config)
    client = _page_client(app)
    first, second, third = store.queue[:3]
    for episode, score in ((first, 0.2), (second, None), (third, 0.9)):
        state = client.post("/api/labels", json={"annotator": "ada", "episode_id": episode, "score": score}).json()
    assert (state["done"], state["skipped"]) == (3, 1)
    # Undo: the latest answer goes, its episode is next again, and the merged scores no longer hold it.
    state = client.post("/api/labels/undo", json={"annotator": "ada"}).json()
    assert state["next"] == third and (state["done"], state["skipped"]) == (2, 1)
    assert read_score_file(tmp_path / "run" / "labels" / "scores.json") == {first: 0.2}
    # Revise: a second score of an episode replaces the first.
    client.post("/api/labels", json={"annotator": "ada", "episode_id": first, "score": 0.6})
    assert read_score_file(tmp_path / "run" / "labels" / "scores.json") == {first: 0.6}
    # Undo withdraws the revision (the latest answer), then the skip; nothing left to undo changes nothing.
    for _ in range(4):
        state = client.post("/api/labels/undo", json={"annotator": "ada"}).json()
    assert (state["done"], state["skipped"], state["next"]) == (0, 0, first)
    assert client.post("/api/labels/undo", json={"annotator": "x" * 100}).status_code == 422
    assert client.post("/api/labels/undo", json={}).status_code == 400


def test_the_page_gets_the_wish_the_legend_and_each_frame_of_the_replay(grid_run):
    import imageio.v3 as iio

    config, _ = grid_run
    app, store = build_labelling(config)
    client = _page_client(app)
    state = client.get("/api/state", params={"annotator": "ada"}).json()
    assert state["wish"] == "preference: +1 for each step in_desired"
    assert {"label": "the agent", "colour": "#285adc"} in state["legend"] and len(state["legend"]) == 4
    episode = state["next"]
    info = client.get(f"/api/episodes/{episode}/frames").json()
    stored = RunDirectory(config).open_trajectories().episodes([episode])[0]
    length = int(stored["mask"].sum())
    assert info["frames"] == length and info["steps"] == list(range(length)) and info["fps"] == 8
    first, last = (client.get(f"/api/episodes/{episode}/frames/{i}.png") for i in (0, length - 1))
    assert first.headers["content-type"] == "image/png" and iio.imread(first.content).shape == (240, 240, 3)
    assert not (iio.imread(first.content) == iio.imread(last.content)).all()  # the agent moved
    gif = iio.imread(client.get(f"/api/episodes/{episode}.gif").content)  # drawn as the GIF is
    assert (gif[0][..., :3] == iio.imread(first.content)).all()
    answers = {
        f"/api/episodes/{episode}/frames/{length}.png": (404, f"frames 0 to {length - 1}"),
        f"/api/episodes/{episode}/frames/x.png": (404, "not 'x'"),
        "/api/episodes/abc/frames": (400, "not an episode id"),
        f"/api/episodes/{max(store.queue) + 100}/frames": (404, "not in the labelling queue"),
    }
    for url, (status, words) in answers.items():
        answer = client.get(url)
        assert answer.status_code == status and words in answer.json()["error"], url


def test_scores_are_checked_stored_per_annotator_and_merged_for_train_intent(grid_run):
    config, run_dir = grid_run
    app, store = build_labelling(config)
    client = _page_client(app)
    assert store.queue == labelling_queue(torch.arange(12), 10, config["intent"]["seed"])
    state = client.get("/api/state", params={"annotator": "ada"}).json()
    assert state["next"] == store.queue[0] and (state["done"], state["total"]) == (0, 10)
    # The finished page names the next step: training on these scores.
    assert state["next_command"].endswith(f"intent.score_file={run_dir / 'labels' / 'scores.json'}")
    gif = client.get(f"/api/episodes/{state['next']}.gif")
    assert gif.status_code == 200 and gif.content[:6] == b"GIF89a"
    # Bad requests get a clear error and change nothing.
    for body, status, message in [
        ({"annotator": "ada", "episode_id": 99, "score": 0.5}, 404, "episode 99 is not in the labelling queue"),
        ({"annotator": "ada", "episode_id": store.queue[0], "score": 1.5}, 422, r"must lie in \[0.0, 1.0\]"),
        ({"annotator": "ada", "episode_id": store.queue[0], "score": "0.5"}, 422, "must be a finite number"),
        ({"annotator": "", "episode_id": store.queue[0], "score": 0.5}, 422, "annotator must be a name"),
        ({"annotator": "ada", "episode_id": True, "score": 0.5}, 422, "episode id must be an integer"),
    ]:
        answer = client.post("/api/labels", json=body)
        assert answer.status_code == status and __import__("re").search(message, answer.json()["error"]), answer.json()
    nan = client.post(
        "/api/labels",
        content=b'{"annotator": "ada", "episode_id": %d, "score": NaN}' % store.queue[0],
        headers={"Content-Type": "application/json"},
    )
    assert nan.status_code == 422 and "finite" in nan.json()["error"]
    assert not (run_dir / "labels" / "scores.json").exists()
    # Two annotators; a skip; the merged file holds the mean per scored episode.
    for i, episode in enumerate(store.queue[:5]):
        assert (
            client.post("/api/labels", json={"annotator": "ada", "episode_id": episode, "score": i / 4}).status_code
            == 200
        )
        assert (
            client.post("/api/labels", json={"annotator": "bob", "episode_id": episode, "score": 1 - i / 4}).status_code
            == 200
        )
    client.post("/api/labels", json={"annotator": "ada", "episode_id": store.queue[5], "score": None})
    merged = read_score_file(run_dir / "labels" / "scores.json")
    assert merged == {episode: 0.5 for episode in store.queue[:5]}
    state = client.get("/api/state", params={"annotator": "ada"}).json()
    assert state["next"] == store.queue[6] and state["done"] == 6
    (pair,) = state["agreement"]["pairs"]
    assert pair["annotators"] == ["ada", "bob"] and pair["episodes"] == 5 and pair["pearson"] == pytest.approx(-1.0)
    # A restart resumes the queue from the files.
    _, restarted = build_labelling(config)
    assert restarted.next_item("ada") == store.queue[6] and restarted.next_item("carol") == store.queue[0]
    # The scores train the intent model.
    summary = train_intent(
        {**config, "intent": {**config["intent"], "episodes": 5, "score_file": str(run_dir / "labels" / "scores.json")}}
    )
    assert summary["labelled_episodes"] == 5


def test_pairs_are_shown_side_by_side_answered_stored_and_read_by_train_intent(grid_run):
    config, run_dir = grid_run
    config = {**config, "intent": {**config["intent"], "feedback": "pairwise", "pairs": 6}}
    app, store = build_labelling(config)
    client = _page_client(app)
    # The queue: the simulated user's draw of pairs among the intent stage's episodes, each question once.
    assert store.queue == pair_queue(torch.arange(12), 10, 6, config["intent"]["seed"])
    assert len({frozenset(pair) for pair in store.queue}) == len(store.queue) > 1
    episodes = set(labelling_queue(torch.arange(12), 10, config["intent"]["seed"]))
    assert all(a != b and {a, b} <= episodes for a, b in store.queue)
    state = client.get("/api/state", params={"annotator": "ada"}).json()
    assert (state["feedback"], state["next"], state["total"]) == ("pairwise", list(store.queue[0]), len(store.queue))
    comparisons = run_dir / "labels" / "comparisons.json"
    assert state["next_command"].endswith(f"intent.feedback=pairwise intent.pair_file={comparisons}")
    for episode in state["next"]:  # both replays are served
        assert client.get(f"/api/episodes/{episode}/frames").json()["frames"] > 0
    # Bad answers get a clear error and change nothing.
    first = list(store.queue[0])
    for body, status, message in [
        ({"annotator": "ada", "pair": first, "preference": 0.7}, 422, r"takes 1 \(the first is closer\), 0.5"),
        ({"annotator": "ada", "pair": first[::-1], "preference": 1}, 404, "is not in the labelling queue"),
        ({"annotator": "ada", "pair": first[0], "preference": 1}, 422, "a pair is two episode ids"),
        ({"annotator": "ada", "episode_id": first[0], "score": 1}, 400, "annotator, pair, preference"),
    ]:
        answer = client.post("/api/labels", json=body)
        assert answer.status_code == status and __import__("re").search(message, answer.json()["error"]), answer.json()
    assert not comparisons.exists()
    # Left, equal, skip, right; a second annotator disagrees on the first pair; the file holds the mean per pair.
    for pair, preference in zip(store.queue[:4], (1, 0.5, None, 0)):
        state = client.post("/api/labels", json={"annotator": "ada", "pair": list(pair), "preference": preference})
    client.post("/api/labels", json={"annotator": "bob", "pair": first, "preference": 0})
    state = client.get("/api/state", params={"annotator": "ada"}).json()
    assert (state["done"], state["skipped"], state["next"]) == (4, 1, list(store.queue[4]))
    expected = {store.queue[0]: 0.5, store.queue[1]: 0.5, store.queue[3]: 0.0}
    assert {(a, b): y for a, b, y in read_pair_file(comparisons)} == expected
    (pair,) = state["agreement"]["pairs"]
    assert pair["annotators"] == ["ada", "bob"] and pair["episodes"] == 1 and pair["mean_abs_difference"] == 1.0
    # Undo withdraws the latest answer; a restart resumes from the files.
    assert client.post("/api/labels/undo", json={"annotator": "ada"}).json()["next"] == list(store.queue[3])
    client.post("/api/labels", json={"annotator": "ada", "pair": list(store.queue[3]), "preference": 0})
    _, restarted = build_labelling(config)
    assert restarted.next_item("ada") == store.queue[4] and restarted.next_item("carol") == store.queue[0]
    # The comparisons train the intent model (every one of them, BradleyTerryLoss).
    intent = {**config["intent"], "pairs": None, "pair_file": str(comparisons)}
    summary = train_intent({**config, "intent": intent})
    assert (summary["pairs"], summary["labelled_episodes"]) == (3, len({e for p in expected for e in p}))


def test_the_app_refuses_other_hosts_origins_and_untokened_or_oversized_writes(grid_run):
    """DNS rebinding (another Host), cross-site writes (text/plain from another origin, no token), huge or deeply
    nested bodies and numbers too large for a float: each a 4xx naming the problem, nothing written."""
    config, run_dir = grid_run
    app, store = build_labelling(config)
    client = _page_client(app)
    page = client.get("/")
    for header, value in SECURITY_HEADERS.items():
        assert page.headers[header] == value
    assert "script-src 'self'" in page.headers["Content-Security-Policy"] and "<script>" not in page.text
    assert client.get("/page.js").status_code == 200 and client.get("/page.css").status_code == 200
    rebound = TestClient(app, base_url="http://evil.example:8000")
    assert rebound.get("/api/state").status_code == 400 and rebound.get("/").status_code == 400
    label = {"annotator": "mallory", "episode_id": store.queue[0], "score": 0.5}
    attacks = [
        ({"content": json.dumps(label), "headers": {"Content-Type": "text/plain"}}, 415, "Content-Type"),
        ({"json": label, "headers": {"Origin": "http://evil.example"}}, 403, "labelling page itself"),
        ({"json": label, "headers": {TOKEN_HEADER: "guessed"}}, 403, "write token"),
        ({"content": b"[" * 5000, "headers": {"Content-Type": "application/json"}}, 413, "larger than"),
        ({"content": b"[" * 2000 + b"]" * 2000, "headers": {"Content-Type": "application/json"}}, 400, "JSON"),
        ({"json": {**label, "score": 10**400}}, 422, "finite number"),
        ({"json": {**label, "episode_id": 10**400}}, 404, "not in the labelling queue"),
        ({"json": {**label, "annotator": "x" * 5000}}, 413, "larger than"),
    ]
    for request, status, message in attacks:
        answer = client.post("/api/labels", **request)
        assert answer.status_code == status and message in answer.json()["error"], (request, answer.text)
    assert MAX_BODY_BYTES < 5000
    assert client.get(f"/api/episodes/{'9' * 5000}.gif").status_code == 400
    assert client.get("/api/state", params={"annotator": "x" * 100}).status_code == 422
    assert not (run_dir / "labels" / "labels.json").exists()
    # The page's own write (same origin, the token) goes through.
    same_origin = client.post("/api/labels", json=label, headers={"Origin": "http://127.0.0.1:8000"})
    assert same_origin.status_code == 200
    # Another server's token does not write here.
    other, _ = build_labelling(config)
    assert (
        client.post("/api/labels", json=label, headers={TOKEN_HEADER: _page_token(_page_client(other))}).status_code
        == 403
    )


def test_a_damaged_labels_file_is_named_not_a_500(grid_run):
    config, run_dir = grid_run
    app, store = build_labelling(config)
    client = _page_client(app)
    assert (
        client.post("/api/labels", json={"annotator": "ada", "episode_id": store.queue[0], "score": 0.5}).status_code
        == 200
    )
    (run_dir / "labels" / "labels.json").write_text('{"ada": {"3": "high"')
    answer = client.get("/api/state", params={"annotator": "ada"})
    assert answer.status_code == 503 and "labels.json is damaged" in answer.json()["error"]
    with pytest.raises(ConfigError, match="labels.json is damaged"):
        build_labelling(config)
    for payload in ("[1, 2]", '{"ada": [1]}', '{"ada": {"x": 0.5}}', '{"ada": {"3": Infinity}}'):
        (run_dir / "labels" / "labels.json").write_text(payload)
        with pytest.raises(LabelsDamaged, match="move it away"):
            LabelStore(run_dir / "labels", store.queue, (0.0, 1.0)).labels()


def test_agreement_is_kept_per_pair_as_scores_arrive(tmp_path):
    """The running sums give what a full recount gives, through rescoring, skips and another process's write."""
    store = LabelStore(tmp_path, list(range(6)), (0.0, 1.0))
    scores = {"ada": [0.1, 0.4, 0.9, 0.3, 0.7], "bob": [0.2, 0.5, 0.7, None, 0.9], "cy": [0.9, 0.1, 0.5, 0.5, 0.5]}
    for name, values in scores.items():
        for episode, score in enumerate(values):
            store.record(name, episode, score)
    store.record("ada", 2, 0.2)  # rescored
    store.record("bob", 4, None)  # rescored as a skip
    incremental = store.agreement()
    recount = LabelStore(tmp_path, list(range(6)), (0.0, 1.0)).agreement()
    assert [p["annotators"] for p in incremental["pairs"]] == [p["annotators"] for p in recount["pairs"]]
    for a, b in zip(incremental["pairs"], recount["pairs"]):
        assert a["episodes"] == b["episodes"] and a["mean_abs_difference"] == pytest.approx(b["mean_abs_difference"])
        assert a.get("pearson") == pytest.approx(b.get("pearson"))
    ada_bob = incremental["pairs"][0]
    assert ada_bob["annotators"] == ["ada", "bob"] and ada_bob["episodes"] == 3  # episodes 0, 1, 2
    x, y = torch.tensor([0.1, 0.4, 0.2], dtype=torch.float64), torch.tensor([0.2, 0.5, 0.7], dtype=torch.float64)
    assert ada_bob["pearson"] == pytest.approx(float(torch.corrcoef(torch.stack([x, y]))[0, 1]))
    # A second store (another process) writes: this one reads the file again and recounts.
    LabelStore(tmp_path, list(range(6)), (0.0, 1.0)).record("dee", 0, 0.3)
    assert "dee" in store.agreement()["annotators"]
    # A killed writer's temporary is cleaned up; a live one's is left alone.
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    (tmp_path / f".labels.json.{dead.pid}.1.tmp").write_text("{")
    (tmp_path / f".labels.json.{os.getpid()}.1.tmp").write_text("{")
    LabelStore(tmp_path, list(range(6)), (0.0, 1.0))
    assert not (tmp_path / f".labels.json.{dead.pid}.1.tmp").exists()
    assert (tmp_path / f".labels.json.{os.getpid()}.1.tmp").exists()


def test_a_server_on_every_interface_needs_its_host_names():
    with pytest.raises(ConfigError, match="label.allowed_hosts"):
        load_config("quickstart", ["label.host=0.0.0.0"])
    with pytest.raises(ConfigError, match="without scheme or port"):
        load_config("quickstart", ["label.host=0.0.0.0", "label.allowed_hosts=[http://box:80]"])
    from torchrl_fusion.labelling.serve import allowed_hosts

    assert allowed_hosts(load_config("quickstart", [])["label"]) == ["127.0.0.1", "localhost"]
    assert allowed_hosts(load_config("quickstart", ["label.host=0.0.0.0", "label.allowed_hosts=[box]"])["label"]) == [
        "box"
    ]


def test_concurrent_writers_lose_nothing(tmp_path):
    """Two tabs (threads of one server) and a second process record at once: every score is kept."""
    queue = list(range(60))
    store = LabelStore(tmp_path, queue, (0.0, 1.0))
    script = (
        f"from torchrl_fusion.labelling import LabelStore\n"
        f"store = LabelStore({str(tmp_path)!r}, list(range(60)), (0.0, 1.0))\n"
        f"for i in range(40, 60): store.record('proc', i, 0.25)\n"
    )
    process = subprocess.Popen([sys.executable, "-c", script])
    threads = [
        threading.Thread(target=lambda name=name, part=part: [store.record(name, i, 0.5) for i in part])
        for name, part in (("tab1", range(0, 20)), ("tab2", range(20, 40)))
    ]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert process.wait(timeout=120) == 0
    labels = store.labels()
    assert {name: len(entries) for name, entries in labels.items()} == {"tab1": 20, "tab2": 20, "proc": 20}
    assert len(read_score_file(tmp_path / "scores.json")) == 60


def test_binary_feedback_takes_good_or_bad_only(tmp_path):
    store = LabelStore(tmp_path, [3, 4], (0.0, 10.0), binary=True)
    store.record("ada", 3, 1)
    with pytest.raises(ValueError, match=r"binary feedback takes 0 \(bad\) or 1 \(good\), got 0.5"):
        store.record("ada", 4, 0.5)
    assert store.labels() == {"ada": {3: 1.0}}


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


CHROMIUM, CHROMEDRIVER = shutil.which("chromium"), shutil.which("chromedriver")


def _label_server(command: list[str], port: int) -> subprocess.Popen:
    """``recipes/label.py`` started with ``command``, once it accepts connections on ``port``."""
    server = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    deadline = time.time() + 120
    while True:
        try:
            socket.create_connection(("127.0.0.1", port), timeout=1).close()
            return server
        except OSError:
            assert server.poll() is None and time.time() < deadline, server.stdout.read()
            time.sleep(0.2)


def _headless_chromium(tmp_path):
    """Debian's Chromium driven by selenium (nothing downloaded); skipped without it, except in CI (``CI=true``),
    where a skip is a failure."""
    if not (CHROMIUM and CHROMEDRIVER):
        if os.environ.get("CI") == "true":
            pytest.fail("CI must install chromium and chromium-driver (apt-get) for the browser test")
        pytest.skip("Debian's chromium and chromium-driver are not installed")
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for flag in (
        "--headless=new",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-dev-shm-usage",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        f"--user-data-dir={tmp_path / 'chromium'}",
        "--window-size=900,900",
        "--host-resolver-rules=MAP evil.example 127.0.0.1",  # a DNS-rebinding name for the Host check
    ):
        options.add_argument(flag)
    return webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)


def _start_labelling(driver, port: int, total: int):
    """Opens the page as annotator ``ada`` (Enter in the name field starts); returns ``(wait, progress)``."""
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys
    from selenium.webdriver.support.ui import WebDriverWait

    wait = WebDriverWait(driver, 30)
    driver.get(f"http://127.0.0.1:{port}/")
    driver.find_element(By.ID, "annotator").send_keys("ada" + Keys.ENTER)
    progress = lambda: driver.find_element(By.ID, "progress").text  # noqa: E731
    wait.until(lambda d: progress() == f"0 of {total} labelled")
    return wait, progress


def _label_command(run_dir, port: int, *overrides: str) -> list[str]:
    return [
        sys.executable,
        str(REPO / "recipes" / "label.py"),
        "--config-name",
        "quickstart",
        f"run.dir={run_dir}",
        "intent.episodes=10",
        "env.registration.start=null",
        f"label.port={port}",
        *overrides,
    ]


@pytest.mark.slow
def test_label_five_episodes_in_a_real_browser_and_restart(grid_run, tmp_path):
    """Headless Chromium (Debian's, driven by selenium; nothing downloaded) plays an episode, scores five with the
    keyboard and the buttons, the server restarts, and the page resumes at the sixth; the score file holds the five.
    Skipped without Chromium, except in CI (``CI=true``), where a skip is a failure."""
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys
    from selenium.webdriver.support.ui import WebDriverWait

    config, run_dir = grid_run
    port = _free_port()
    command = _label_command(run_dir, port)
    driver = _headless_chromium(tmp_path)
    server = _label_server(command, port)
    started = time.perf_counter()
    try:
        wait = WebDriverWait(driver, 30)
        driver.get(f"http://127.0.0.1:{port}/")
        driver.find_element(By.ID, "annotator").send_keys("ada" + Keys.ENTER)  # Enter in the name field starts
        progress = lambda: driver.find_element(By.ID, "progress").text  # noqa: E731
        wait.until(lambda d: progress() == "0 of 10 labelled")
        # The episode plays: a frame loaded and has a size, and the frames move on.
        wait.until(
            lambda d: d.execute_script(
                "const i = document.getElementById('replay'); return i.complete && i.naturalWidth > 0;"
            )
        )
        frame = lambda: driver.find_element(By.ID, "frame").text  # noqa: E731  "step 3 · frame 4 of 20"
        shown = frame()
        wait.until(lambda d: frame() != shown)
        # The page says which wish is scored, and what the replay's colours mean.
        assert (
            "The wish you score for — preference: +1 for each step in_desired"
            in driver.find_element(By.ID, "wish").text
        )
        legend = [item.text for item in driver.find_elements(By.CSS_SELECTOR, "#legend li")]
        assert legend == ["desired cells", "undesired cells", "the target", "the agent"]
        body = driver.find_element(By.TAG_NAME, "body")
        # Pause, step on and back, and speed: the keys the buttons name.
        body.send_keys("p")
        paused = frame()
        time.sleep(0.6)  # 4.8 frames at 8 per second, had it kept playing
        assert frame() == paused and driver.find_element(By.ID, "play-label").text == "Play"
        index = lambda: int(frame().split("frame ")[1].split(" of")[0])  # noqa: E731
        before = index()
        body.send_keys(".")
        assert index() == before % int(frame().split(" of ")[1]) + 1
        body.send_keys(",")
        assert index() == before
        body.send_keys("]")
        assert driver.find_element(By.ID, "speed").get_attribute("value") == "2"
        body.send_keys("p")
        assert driver.find_element(By.ID, "play-label").text == "Pause"
        for n in range(5):
            body.send_keys(Keys.ARROW_RIGHT * n)  # 0.5, 0.55, 0.6, ... by keyboard
            if n % 2:
                body.send_keys(Keys.ENTER)
            else:
                driver.find_element(By.ID, "submit").click()
            wait.until(lambda d, n=n: progress() == f"{n + 1} of 10 labelled")
        body.send_keys(Keys.CONTROL + "s")  # a browser shortcut, not the skip key: it records nothing
        time.sleep(1.0)
        assert progress() == "5 of 10 labelled"
        body.send_keys("u")  # undo the last answer, then give it again (0.7)
        wait.until(lambda d: progress() == "4 of 10 labelled")
        body.send_keys(Keys.ARROW_RIGHT * 4 + Keys.ENTER)
        wait.until(lambda d: progress() == "5 of 10 labelled")
        (run_dir / "labels").mkdir(exist_ok=True)
        driver.save_screenshot(str(tmp_path / "labelling.png"))
        server.terminate()
        server.wait(timeout=30)
        server = _label_server(command, port)  # a restart: the page resumes where the files say
        driver.refresh()
        wait.until(lambda d: progress() == "5 of 10 labelled")
        # An annotator's name is user data: one that is HTML is shown as text in the agreement table, never run.
        hostile = '<img src=x onerror="window.__xss = 1">'
        first = labelling_queue(torch.arange(12), 10, config["intent"]["seed"])[0]
        driver.execute_async_script(
            "const done = arguments[arguments.length - 1];"
            "const token = document.querySelector('meta[name=\"labelling-token\"]').content;"
            "fetch('/api/labels', {method: 'POST', headers: {'Content-Type': 'application/json',"
            " 'X-Labelling-Token': token},"
            " body: JSON.stringify({annotator: arguments[0], episode_id: arguments[1], score: 0.5})}).then(done);",
            hostile,
            int(first),
        )
        driver.refresh()
        wait.until(lambda d: progress() == "5 of 10 labelled")
        wait.until(lambda d: hostile in d.find_element(By.ID, "agreement").text)
        assert driver.execute_script("return window.__xss") is None
        assert not driver.find_elements(By.CSS_SELECTOR, "#agreement img")
        # A page of another origin tries to write scores: a "simple" text/plain POST (no preflight) and a JSON one.
        attacker_port = _free_port()
        (tmp_path / "attack").mkdir()
        (tmp_path / "attack" / "index.html").write_text(
            "<script>const label = JSON.stringify({annotator: 'mallory', episode_id: %d, score: 1});"
            "Promise.allSettled(["
            "fetch('http://127.0.0.1:%d/api/labels', {method: 'POST', mode: 'no-cors',"
            " headers: {'Content-Type': 'text/plain'}, body: label}),"
            "fetch('http://127.0.0.1:%d/api/labels', {method: 'POST', headers: {'Content-Type': 'application/json'},"
            " body: label})]).then(() => { document.title = 'sent'; });</script>" % (int(first), port, port)
        )
        attacker = subprocess.Popen(
            [sys.executable, "-m", "http.server", str(attacker_port), "--bind", "127.0.0.1"],
            cwd=tmp_path / "attack",
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        try:
            deadline = time.time() + 30
            while True:
                try:
                    socket.create_connection(("127.0.0.1", attacker_port), timeout=1).close()
                    break
                except OSError:
                    assert time.time() < deadline
                    time.sleep(0.2)
            driver.get(f"http://127.0.0.1:{attacker_port}/")
            wait.until(lambda d: d.title == "sent")
        finally:
            attacker.terminate()
            attacker.wait(timeout=30)
        assert "mallory" not in json.loads((run_dir / "labels" / "labels.json").read_text())
        # DNS rebinding: a name that resolves to this machine is not a Host the server answers to.
        driver.get(f"http://evil.example:{port}/")
        assert "Invalid host header" in driver.find_element(By.TAG_NAME, "body").text
        assert not driver.find_elements(By.ID, "annotator")
    finally:
        driver.quit()
        server.terminate()
        server.wait(timeout=30)
    scores = read_score_file(run_dir / "labels" / "scores.json")
    queue = labelling_queue(torch.arange(12), 10, config["intent"]["seed"])
    assert sorted(scores) == sorted(queue[:5])
    assert [scores[e] for e in queue[:5]] == pytest.approx([0.5, 0.55, 0.6, 0.65, 0.7])
    screenshot = os.environ.get("TORCHRL_FUSION_SCREENSHOT")
    if screenshot:  # the README's picture: TORCHRL_FUSION_SCREENSHOT=docs/labelling.png pytest -k real_browser
        shutil.copy(tmp_path / "labelling.png", screenshot)
    print(f"browser test: {time.perf_counter() - started:.1f} s after the first server start")
    assert json.loads((run_dir / "labels" / "labels.json").read_text())["ada"]


@pytest.mark.slow
def test_compare_five_pairs_in_a_real_browser_and_restart(grid_run, tmp_path):
    """Pairwise mode in headless Chromium: both replays play side by side, five pairs are answered with the keyboard
    and the buttons (left, right, equal), the server restarts, and the page resumes at the sixth pair; the comparison
    file holds the five answers."""
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys

    config, run_dir = grid_run
    port = _free_port()
    command = _label_command(run_dir, port, "intent.feedback=pairwise", "intent.pairs=8")
    queue = pair_queue(torch.arange(12), 10, 8, config["intent"]["seed"])
    driver = _headless_chromium(tmp_path)
    server = _label_server(command, port)
    try:
        wait, progress = _start_labelling(driver, port, len(queue))
        for image in ("replay", "replay-right"):  # both episodes play
            wait.until(
                lambda d, image=image: d.execute_script(
                    f"const i = document.getElementById('{image}'); return i.complete && i.naturalWidth > 0;"
                )
            )
        right = lambda: driver.find_element(By.ID, "frame-right").text  # noqa: E731  "right: step 3 · frame 4 of 20"
        shown = right()
        wait.until(lambda d: right() != shown and right().startswith("right: step "))
        assert driver.find_element(By.ID, "frame").text.startswith("left: step ")
        what = driver.find_element(By.ID, "what").text
        assert what.startswith(f"Left: episode {queue[0][0]} · right: episode {queue[0][1]}")
        assert "Choose the replay that does more of what the wish asks" in driver.find_element(By.ID, "wish").text
        assert driver.find_element(By.ID, "pairwise").is_displayed()
        assert not driver.find_element(By.ID, "graded").is_displayed()
        body = driver.find_element(By.TAG_NAME, "body")
        answers = [Keys.ARROW_LEFT, Keys.ARROW_RIGHT, "e", "right", "left"]  # keys, then buttons
        for n, answer in enumerate(answers):
            if len(answer) == 1:
                body.send_keys(answer)
            else:
                driver.find_element(By.ID, answer).click()
            wait.until(lambda d, n=n: progress() == f"{n + 1} of {len(queue)} labelled")
        assert driver.find_element(By.ID, "what").text.startswith(f"Left: episode {queue[5][0]} ")
        server.terminate()
        server.wait(timeout=30)
        server = _label_server(command, port)  # a restart: the page resumes at the sixth pair
        driver.refresh()
        wait.until(lambda d: progress() == f"5 of {len(queue)} labelled")
        assert driver.find_element(By.ID, "what").text.startswith(f"Left: episode {queue[5][0]} ")
    finally:
        driver.quit()
        server.terminate()
        server.wait(timeout=30)
    answered = {(a, b): y for a, b, y in read_pair_file(run_dir / "labels" / "comparisons.json")}
    assert answered == dict(zip(queue[:5], (1.0, 0.0, 0.5, 0.0, 1.0)))


@pytest.mark.slow
def test_the_queue_in_active_order_in_a_real_browser_and_restart(grid_run, tmp_path):
    """``label.order=active`` in headless Chromium: after three scores the server ranks the unscored episodes by a
    real ensemble's disagreement; the page then shows the episode the saved order puts first, and after a restart the
    same one."""
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys

    config, run_dir = grid_run
    port = _free_port()
    command = _label_command(run_dir, port, "label.order=active", "label.refit_every=3")
    drawn = labelling_queue(torch.arange(12), 10, config["intent"]["seed"])
    driver = _headless_chromium(tmp_path)
    server = _label_server(command, port)
    try:
        wait, progress = _start_labelling(driver, port, 10)
        order = lambda: driver.find_element(By.ID, "order").text  # noqa: E731
        assert order() == "active order: ranked 0× (every 3 scores)"
        body = driver.find_element(By.TAG_NAME, "body")
        for n in range(3):
            body.send_keys(Keys.ARROW_RIGHT * (2 * n) + Keys.ENTER)  # 0.5, 0.6, 0.7
            wait.until(lambda d, n=n: progress() == f"{n + 1} of 10 labelled")
        deadline = time.time() + 180  # the ensemble's training: seconds here, longer on a loaded machine
        while "ranked 1×" not in order() or "ranking" in order():
            assert time.time() < deadline, order()
            time.sleep(1.0)
            driver.refresh()
            wait.until(lambda d: progress() == "3 of 10 labelled")
        saved = json.loads((run_dir / "labels" / "queue.json").read_text())
        assert [int(e) for e in saved[:3]] == drawn[:3] and sorted(int(e) for e in saved) == sorted(drawn)
        what = lambda: driver.find_element(By.ID, "what").text  # noqa: E731
        assert what().startswith(f"Episode {saved[3]} ")
        server.terminate()
        server.wait(timeout=30)
        server = _label_server(command, port)  # a restart resumes the active order
        driver.refresh()
        wait.until(lambda d: progress() == "3 of 10 labelled")
        assert what().startswith(f"Episode {saved[3]} ") and "ranked 0×" in order()
    finally:
        driver.quit()
        server.terminate()
        server.wait(timeout=30)
