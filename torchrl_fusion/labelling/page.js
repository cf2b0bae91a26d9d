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
    row(["annotators", "episodes", "mean |difference|", "Pearson r"], "th");
    for (const p of pairs) {
      row([p.annotators.join(" · "), String(p.episodes), p.mean_abs_difference.toFixed(3),
           p.pearson === undefined ? "—" : p.pearson.toFixed(3)], "td");
    }
    agreement.appendChild(table);
  }
  if (!s.annotator) return;
  $("finished").hidden = s.next !== null;
  $("next-command").textContent = s.next_command || "";
  $("work").hidden = s.next === null;
  if (s.next === null) return;
  $("episode").textContent = s.next;
  $("replay").src = `/api/episodes/${s.next}.gif`;
  $("graded").hidden = s.feedback !== "graded";
  $("binary").hidden = s.feedback !== "binary";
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

// Writes carry the page's token: a page of another origin cannot read it, so it cannot write scores.
const token = document.querySelector('meta[name="labelling-token"]').content;

async function label(score) {
  if (!state || state.next === null) return;
  const s = await call("/api/labels", {method: "POST",
    headers: {"Content-Type": "application/json", "X-Labelling-Token": token},
    body: JSON.stringify({annotator: name(), episode_id: state.next, score: score})});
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
$("skip").onclick = () => label(null);
$("undo").onclick = async () => {
  const s = await call("/api/labels/undo", {method: "POST",
    headers: {"Content-Type": "application/json", "X-Labelling-Token": token},
    body: JSON.stringify({annotator: name()})});
  if (s) show(s);
};
$("again").onclick = () => { $("replay").src = `/api/episodes/${state.next}.gif?again=${Date.now()}`; };
document.addEventListener("keydown", (event) => {
  if (event.target === $("annotator") || !state || state.next === null) return;
  if (event.ctrlKey || event.metaKey || event.altKey) return;  // the browser's shortcuts (Ctrl+S) record nothing
  const slider = $("slider");
  const step = (state.range[1] - state.range[0]) / 20;
  if (event.key === "Enter" && state.feedback === "graded") label(Number(slider.value));
  else if (event.key === "g" && state.feedback === "binary") label(1);
  else if (event.key === "b" && state.feedback === "binary") label(0);
  else if (event.key === "s") label(null);
  else if (event.key === "r") $("again").onclick();
  else if (event.key === "u") $("undo").onclick();
  else if (event.key === "ArrowRight" || event.key === "ArrowLeft") {
    slider.value = Number(slider.value) + (event.key === "ArrowRight" ? step : -step);
    slider.oninput();
  } else return;
  event.preventDefault();
});
$("annotator").value = sessionStorage.getItem("annotator") || localStorage.getItem("annotator") || "";
refresh();
