"use strict";
let state = null;
const $ = (id) => document.getElementById(id);
const name = () => $("annotator").value.trim();

function show(s) {
  state = s;
  $("title").textContent = s.title;
  const skipped = s.skipped ? ` (${s.skipped} skipped)` : "";
  $("progress").textContent = s.annotator ? `${s.done} of ${s.total} labelled${skipped}` : "";
  $("undo").disabled = !s.annotator || s.done === 0;
  const order = s.order;
  $("order").textContent = order.order !== "active" ? "" : `active order: ranked ${order.refits}× (every `
    + `${order.every} scores)${order.ranking ? ", ranking…" : ""}${order.error ? ` — ${order.error}` : ""}`;
  const pairs = s.agreement.pairs;
  // Built from text nodes only: annotator names are user data and must never be parsed as HTML.
  const agreement = $("agreement");
  agreement.replaceChildren();
  if (pairs.length === 0) {
    agreement.textContent = "No episode has two scores yet.";
  } else {
    const table = document.createElement("table");
    const row = (cells, tag) => {
      const tr = table.insertRow();
      for (const text of cells) {
        const cell = document.createElement(tag);
        cell.textContent = text;
        tr.appendChild(cell);
      }
    };
    row(["annotators", s.feedback === "pairwise" ? "pairs" : "episodes", "mean |difference|", "Pearson r"], "th");
    for (const p of pairs) {
      row([p.annotators.join(" · "), String(p.episodes), p.mean_abs_difference.toFixed(3),
           p.pearson === undefined ? "—" : p.pearson.toFixed(3)], "td");
    }
    agreement.appendChild(table);
  }
  const hint = {binary: "Good: the episode does what the wish asks; bad: it does not.",
    graded: "Score an episode higher the more it does what the wish asks.",
    pairwise: "Choose the replay that does more of what the wish asks; equal when neither does more."};
  $("wish").textContent = s.wish ? `The wish you score for — ${s.wish}. ${hint[s.feedback]}` : "";
  const legend = $("legend");
  legend.replaceChildren();
  for (const item of s.legend || []) {
    const entry = document.createElement("li");
    const swatch = document.createElement("span");
    swatch.className = "swatch";
    swatch.style.backgroundColor = item.colour;  // CSSOM, not an inline style attribute: the CSP allows it
    entry.append(swatch, item.label);
    legend.appendChild(entry);
  }
  if (!s.annotator) return;
  $("finished").hidden = s.next !== null;
  $("next-command").textContent = s.next_command || "";
  $("work").hidden = s.next === null;
  if (s.next === null) return;
  const pairwise = s.feedback === "pairwise";
  const episodes = pairwise ? s.next : [s.next];
  $("what").textContent = pairwise
    ? `Left: episode ${episodes[0]} · right: episode ${episodes[1]} — watch both, then say which is closer to your wish.`
    : `Episode ${episodes[0]} — watch it, then score how well it matches your wish.`;
  $("replays").className = pairwise ? "row pair" : "row";
  players[0].side = pairwise ? "left: " : "";
  $("replay-right").hidden = !pairwise;
  $("frame-right").hidden = !pairwise;
  if (episodes.some((episode, i) => players[i].episode !== episode)) {
    Promise.all(episodes.map((episode, i) => load(players[i], episode))).then(() => play(true));
  }
  $("graded").hidden = s.feedback !== "graded";
  $("binary").hidden = s.feedback !== "binary";
  $("pairwise").hidden = !pairwise;
  const slider = $("slider");
  slider.min = s.range[0]; slider.max = s.range[1]; slider.value = (s.range[0] + s.range[1]) / 2;
  $("value").textContent = Number(slider.value).toFixed(2);
}

async function call(url, options) {
  const response = await fetch(url, options);
  const body = await response.json().catch(() => ({error: `the server answered ${response.status}`}));
  if (!response.ok) { $("error").textContent = `Not saved: ${body.error}`; return null; }
  $("error").textContent = "";
  return body;
}

async function refresh() {
  const s = await call(`/api/state?annotator=${encodeURIComponent(name())}`);
  if (s) show(s);
}

// The replays: each episode's frames (PNG each, preloaded), played, paused, stepped and sped up together by the
// page — one player, or two side by side for a comparison.
const replay = (image, label, side) => ({image, label, side, episode: null, steps: [], index: 0, images: []});
const players = [replay("replay", "frame", ""), replay("replay-right", "frame-right", "right: ")];
const clock = {fps: 8, playing: true, timer: null};
const shown = () => (state && state.feedback === "pairwise" ? players : players.slice(0, 1));

async function load(player, episode) {
  player.episode = episode;
  player.images = [];
  const info = await call(`/api/episodes/${episode}/frames`);
  if (!info || player.episode !== episode) return;
  player.steps = info.steps;
  clock.fps = info.fps;
  player.images = info.steps.map((_, i) => {
    const image = new Image();
    image.src = `/api/episodes/${episode}/frames/${i}.png`;
    return image;
  });
  seek(player, 0);
}

function seek(player, index) {
  const count = player.images.length;
  if (count === 0) return;
  player.index = ((index % count) + count) % count;
  $(player.image).src = player.images[player.index].src;
  $(player.label).textContent = `${player.side}step ${player.steps[player.index]} · frame ${player.index + 1} of ${count}`;
}

const seekAll = (by) => shown().forEach((player) => seek(player, by === null ? 0 : player.index + by));

function play(on) {
  clock.playing = on;
  $("play-label").textContent = on ? "Pause" : "Play";
  clearInterval(clock.timer);
  if (on) clock.timer = setInterval(() => seekAll(1), 1000 / (clock.fps * Number($("speed").value)));
}

function faster(by) {
  const speed = $("speed");
  speed.selectedIndex = Math.min(Math.max(speed.selectedIndex + by, 0), speed.options.length - 1);
  play(clock.playing);
}

// Writes carry the page's token: a page of another origin cannot read it, so it cannot write scores.
const token = document.querySelector('meta[name="labelling-token"]').content;

async function label(score) {
  if (!state || state.next === null) return;
  const answer = state.feedback === "pairwise"
    ? {annotator: name(), pair: state.next, preference: score} : {annotator: name(), episode_id: state.next, score};
  const s = await call("/api/labels", {method: "POST",
    headers: {"Content-Type": "application/json", "X-Labelling-Token": token}, body: JSON.stringify(answer)});
  if (s) show(s);
}

// The tab keeps its own annotator (sessionStorage); a new tab starts from the last name used (localStorage).
$("start").onclick = () => {
  sessionStorage.setItem("annotator", name());
  localStorage.setItem("annotator", name());
  refresh();
};
$("annotator").onkeydown = (event) => { if (event.key === "Enter") { event.preventDefault(); $("start").onclick(); } };
$("slider").oninput = () => { $("value").textContent = Number($("slider").value).toFixed(2); };
$("submit").onclick = () => label(Number($("slider").value));
$("good").onclick = () => label(1);
$("bad").onclick = () => label(0);
$("left").onclick = () => label(1);  // the first of the pair is closer
$("equal").onclick = () => label(0.5);
$("right").onclick = () => label(0);
$("skip").onclick = () => label(null);
$("undo").onclick = async () => {
  const s = await call("/api/labels/undo", {method: "POST",
    headers: {"Content-Type": "application/json", "X-Labelling-Token": token},
    body: JSON.stringify({annotator: name()})});
  if (s) show(s);
};
$("again").onclick = () => { seekAll(null); play(true); };
$("play").onclick = () => play(!clock.playing);
$("back").onclick = () => { play(false); seekAll(-1); };
$("forward").onclick = () => { play(false); seekAll(1); };
$("speed").onchange = () => play(clock.playing);
document.addEventListener("keydown", (event) => {
  if (event.target === $("annotator") || !state || state.next === null) return;
  if (event.ctrlKey || event.metaKey || event.altKey) return;  // the browser's shortcuts (Ctrl+S) record nothing
  const slider = $("slider");
  const step = (state.range[1] - state.range[0]) / 20;
  if (event.key === "Enter" && state.feedback === "graded") label(Number(slider.value));
  else if (event.key === "g" && state.feedback === "binary") label(1);
  else if (event.key === "b" && state.feedback === "binary") label(0);
  else if (event.key === "ArrowLeft" && state.feedback === "pairwise") label(1);
  else if (event.key === "ArrowRight" && state.feedback === "pairwise") label(0);
  else if (event.key === "e" && state.feedback === "pairwise") label(0.5);
  else if (event.key === "s") label(null);
  else if (event.key === "r") $("again").onclick();
  else if (event.key === "u") $("undo").onclick();
  else if (event.key === "p") $("play").onclick();
  else if (event.key === ",") $("back").onclick();
  else if (event.key === ".") $("forward").onclick();
  else if (event.key === "[" || event.key === "]") faster(event.key === "]" ? 1 : -1);
  else if ((event.key === "ArrowRight" || event.key === "ArrowLeft") && state.feedback === "graded") {
    slider.value = Number(slider.value) + (event.key === "ArrowRight" ? step : -step);
    slider.oninput();
  } else return;
  event.preventDefault();
});
$("annotator").value = sessionStorage.getItem("annotator") || localStorage.getItem("annotator") || "";
refresh();
