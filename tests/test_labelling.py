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

from torchrl_fusion.data import TrajectoryStorage, read_score_file
from torchrl_fusion.envs import GridNavigationEnv
from torchrl_fusion.envs.registrations import grid, highway, pong
from torchrl_fusion.labelling import LabelStore, build_labelling, labelling_queue
from torchrl_fusion.pipeline import load_config, train_intent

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


def test_scores_are_checked_stored_per_annotator_and_merged_for_train_intent(grid_run):
    config, run_dir = grid_run
    app, store = build_labelling(config)
    client = TestClient(app)
    assert store.queue == labelling_queue(torch.arange(12), 10, config["intent"]["seed"])
    state = client.get("/api/state", params={"annotator": "ada"}).json()
    assert state["next"] == store.queue[0] and (state["done"], state["total"]) == (0, 10)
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
    assert restarted.next_episode("ada") == store.queue[6] and restarted.next_episode("carol") == store.queue[0]
    # The scores train the intent model.
    summary = train_intent(
        {**config, "intent": {**config["intent"], "episodes": 5, "score_file": str(run_dir / "labels" / "scores.json")}}
    )
    assert summary["labelled_episodes"] == 5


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


@pytest.mark.slow
def test_label_five_episodes_in_a_real_browser_and_restart(grid_run, tmp_path):
    """Headless Chromium (Debian's, driven by selenium; nothing downloaded) plays an episode, scores five with the
    keyboard and the buttons, the server restarts, and the page resumes at the sixth; the score file holds the five.
    Skipped without Chromium, except in CI (``CI=true``), where a skip is a failure."""
    if not (CHROMIUM and CHROMEDRIVER):
        if os.environ.get("CI") == "true":
            pytest.fail("CI must install chromium and chromium-driver (apt-get) for the browser test")
        pytest.skip("Debian's chromium and chromium-driver are not installed")
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys
    from selenium.webdriver.support.ui import WebDriverWait

    config, run_dir = grid_run
    port = _free_port()
    command = [
        sys.executable,
        str(REPO / "recipes" / "label.py"),
        "--config-name",
        "quickstart",
        f"run.dir={run_dir}",
        "intent.episodes=10",
        "env.registration.start=null",
        f"label.port={port}",
    ]

    def start_server():
        server = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        deadline = time.time() + 120
        while True:
            try:
                socket.create_connection(("127.0.0.1", port), timeout=1).close()
                return server
            except OSError:
                assert server.poll() is None and time.time() < deadline, server.stdout.read()
                time.sleep(0.2)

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
    ):
        options.add_argument(flag)
    server = start_server()
    started = time.perf_counter()
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)
    try:
        wait = WebDriverWait(driver, 30)
        driver.get(f"http://127.0.0.1:{port}/")
        driver.find_element(By.ID, "annotator").send_keys("ada")
        driver.find_element(By.ID, "start").click()
        progress = lambda: driver.find_element(By.ID, "progress").text  # noqa: E731
        wait.until(lambda d: progress() == "0 of 10 labelled")
        # The episode plays: the GIF loaded and has a size.
        wait.until(
            lambda d: d.execute_script(
                "const i = document.getElementById('replay'); return i.complete && i.naturalWidth > 0;"
            )
        )
        body = driver.find_element(By.TAG_NAME, "body")
        for n in range(5):
            body.send_keys(Keys.ARROW_RIGHT * n)  # 0.5, 0.55, 0.6, ... by keyboard
            if n % 2:
                body.send_keys(Keys.ENTER)
            else:
                driver.find_element(By.ID, "submit").click()
            wait.until(lambda d, n=n: progress() == f"{n + 1} of 10 labelled")
        (run_dir / "labels").mkdir(exist_ok=True)
        driver.save_screenshot(str(tmp_path / "labelling.png"))
        server.terminate()
        server.wait(timeout=30)
        server = start_server()  # a restart: the page resumes where the files say
        driver.refresh()
        wait.until(lambda d: progress() == "5 of 10 labelled")
        # An annotator's name is user data: one that is HTML is shown as text in the agreement table, never run.
        hostile = '<img src=x onerror="window.__xss = 1">'
        first = labelling_queue(torch.arange(12), 10, config["intent"]["seed"])[0]
        driver.execute_async_script(
            "const done = arguments[arguments.length - 1];"
            "fetch('/api/labels', {method: 'POST', headers: {'Content-Type': 'application/json'},"
            " body: JSON.stringify({annotator: arguments[0], episode_id: arguments[1], score: 0.5})}).then(done);",
            hostile,
            int(first),
        )
        driver.refresh()
        wait.until(lambda d: progress() == "5 of 10 labelled")
        wait.until(lambda d: hostile in d.find_element(By.ID, "agreement").text)
        assert driver.execute_script("return window.__xss") is None
        assert not driver.find_elements(By.CSS_SELECTOR, "#agreement img")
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
