// sea_tune service page: plain JavaScript, no build step. Every text a user or a result supplies is set with
// textContent (never innerHTML), so a problem named <script>...</script> shows as text.
"use strict";
const token = new URLSearchParams(location.hash.slice(1)).get("token") || sessionStorage.getItem("sea_tune_token");
if (token) sessionStorage.setItem("sea_tune_token", token);
const FINAL = ["done", "failed", "cancelled"];
let current = null, source = null;

function headers(extra) { return Object.assign(token ? {"Authorization": "Bearer " + token} : {}, extra || {}); }
async function api(path, options) {
  const r = await fetch(path, Object.assign({}, options, {headers: headers((options || {}).headers)}));
  const type = r.headers.get("content-type") || "";
  const body = type.includes("json") ? await r.json() : await r.text();
  if (!r.ok) throw new Error(body && body.message ? body.message : ("HTTP " + r.status));
  return body;
}
function say(text, isError) { const s = document.getElementById("status"); s.textContent = text; s.className = isError ? "error" : ""; }
function cell(row, text) { const td = document.createElement("td"); td.textContent = text; row.appendChild(td); return td; }
function when(t) { return t ? new Date(t * 1000).toLocaleString() : ""; }

async function refreshProblems() {
  const list = await api("/api/problems");
  const body = document.getElementById("problem-list"), pick = document.getElementById("job-problem");
  const chosen = pick.value;
  body.replaceChildren(); pick.replaceChildren();
  for (const p of list) {
    const tr = document.createElement("tr"); tr.className = "clickable"; tr.dataset.id = p.id;
    cell(tr, p.id); cell(tr, p.name); cell(tr, when(p.created_at));
    tr.addEventListener("click", () => showProblem(p.id));
    body.appendChild(tr);
    const o = document.createElement("option"); o.value = p.id; o.textContent = p.id + ": " + p.name; pick.appendChild(o);
  }
  if (chosen) pick.value = chosen; else if (list.length) pick.value = list[list.length - 1].id;
}
async function showProblem(id) {
  const p = await api("/api/problems/" + id);
  document.getElementById("problem-view").hidden = false;
  document.getElementById("problem-title").textContent = "Problem " + p.id + ": " + p.name;
  document.getElementById("problem-parameters").textContent = JSON.stringify(p.parameters, null, 2);
}
async function upload(ev) {
  ev.preventDefault();
  const f = document.getElementById("problem-file").files[0];
  if (!f) { say("choose a TOML problem file first", true); return; }
  try {
    const p = await api("/api/problems", {method: "POST", headers: {"Content-Type": "application/json"},
                                          body: JSON.stringify({text: await f.text()})});
    say("problem " + p.id + " (" + p.name + ") " + (p.new ? "uploaded" : "was already here"));
    await refreshProblems();
    document.getElementById("job-problem").value = p.id;
  } catch (e) { say(e.message, true); }
}
async function submit(ev) {
  ev.preventDefault();
  let options;
  try { options = JSON.parse(document.getElementById("options").value || "{}"); }
  catch (e) { say("options: not JSON: " + e.message, true); return; }
  try {
    const job = await api("/api/jobs", {method: "POST", headers: {"Content-Type": "application/json"}, body: JSON.stringify(
      {kind: document.getElementById("kind").value, problem: Number(document.getElementById("job-problem").value), options})});
    say("job " + job.id + (job.deduplicated ? ": identical to an earlier job, whose result it returns" : " queued"));
    await refreshJobs();
    showJob(job.id);
  } catch (e) { say(e.message, true); }
}
async function refreshJobs() {
  const list = await api("/api/jobs?limit=200");
  const body = document.getElementById("job-list");
  const ticked = new Set(Array.from(body.querySelectorAll("input:checked")).map(i => i.value));
  body.replaceChildren();
  for (const j of list.reverse()) {
    const tr = document.createElement("tr"); tr.className = "clickable"; tr.dataset.id = j.id;
    const box = document.createElement("input"); box.type = "checkbox"; box.value = j.id; box.checked = ticked.has(String(j.id));
    box.disabled = j.state !== "done"; box.addEventListener("click", e => e.stopPropagation());
    cell(tr, "").appendChild(box);
    cell(tr, j.id); cell(tr, j.kind); cell(tr, j.problem_id); cell(tr, j.state).className = "state";
    const bar = document.createElement("progress"); bar.max = 1; bar.value = j.progress; cell(tr, "").appendChild(bar);
    const td = cell(tr, "");
    if (!FINAL.includes(j.state)) {
      const b = document.createElement("button"); b.textContent = "cancel"; b.className = "cancel";
      b.addEventListener("click", async e => { e.stopPropagation();
        try { await api("/api/jobs/" + j.id, {method: "DELETE"}); await refreshJobs(); } catch (x) { say(x.message, true); } });
      td.appendChild(b);
    }
    tr.addEventListener("click", () => showJob(j.id));
    body.appendChild(tr);
  }
}
function showJob(id) {
  current = id;
  if (source) source.close();
  document.getElementById("job-view").hidden = false;
  document.getElementById("job-title").textContent = "Job " + id;
  for (const f of ["fig-bode", "fig-impedance", "fig-front"]) { Plotly.purge(f); document.getElementById(f).replaceChildren(); }
  document.getElementById("job-certificate").textContent = "";
  const link = (el, href) => { const a = document.getElementById(el); a.href = href; };
  link("download-json", "/api/jobs/" + id + "/result.json"); link("download-header", "/api/jobs/" + id + "/export.h");
  link("open-report", "/jobs/" + id + "/report/");
  if (token) {  // the links then need the token: fetch them, and download what came back
    for (const el of ["download-json", "download-header", "open-report"]) document.getElementById(el).onclick = viaFetch;
  }
  if (token) { pollJob(id); return; }  // an EventSource cannot send the token: poll instead
  source = new EventSource("/api/jobs/" + id + "/events");
  source.addEventListener("job", ev => onJob(JSON.parse(ev.data)));
}
async function viaFetch(ev) {
  ev.preventDefault();
  const a = ev.currentTarget, r = await fetch(a.href, {headers: headers()});
  if (!r.ok) { document.getElementById("job-message").textContent = (await r.json()).message; return; }
  const url = URL.createObjectURL(await r.blob());
  const b = document.createElement("a"); b.href = url;
  if (a.hasAttribute("download")) b.download = a.getAttribute("download") || a.href.split("/").pop();  // a file, named
  else b.target = "_blank";  // the report: opened, not saved
  b.click();
  setTimeout(() => URL.revokeObjectURL(url), 60000);
}
async function pollJob(id) {
  while (current === id) {
    const j = await api("/api/jobs/" + id); onJob(j);
    if (FINAL.includes(j.state)) return;
    await new Promise(r => setTimeout(r, 500));
  }
}
function onJob(j) {
  if (j.id !== current) return;
  document.getElementById("job-state").textContent = j.state;
  document.getElementById("job-progress").value = j.progress;
  document.getElementById("job-message").textContent = j.message || "";
  const row = document.querySelector('#job-list tr[data-id="' + j.id + '"] .state');
  if (row) row.textContent = j.state;
  if (FINAL.includes(j.state) && source) { source.close(); source = null; }  // else it reconnects every 3 s
  if (j.state === "done") { drawJob(j); refreshJobs(); }
}
function certificateOf(r) {
  const keep = ["status", "name", "controller", "passive", "min_re_z", "certificate", "binding", "gains", "message"];
  const out = {};
  for (const k of keep) if (r && r[k] !== undefined) out[k] = r[k];
  return Object.keys(out).length ? out : r;
}
function layout(title, ylab) {
  return {title: {text: title}, xaxis: {type: "log", title: {text: "frequency (Hz)"}}, yaxis: {title: {text: ylab}},
          margin: {t: 40, r: 20}, legend: {orientation: "h"}};
}
function curves(subjects, what, suffix) {
  return subjects.map(s => ({x: s.frequency_hz, y: s[what].db, mode: "lines", name: (suffix || "") + s.label}));
}
async function drawJob(j) {
  const result = await api("/api/jobs/" + j.id + "/result.json");
  document.getElementById("job-certificate").textContent = JSON.stringify(certificateOf(result), null, 2);
  if (j.kind === "analyze" || j.kind === "solve") {
    const f = await api("/api/jobs/" + j.id + "/figures.json");
    if (f.subjects.length) {
      Plotly.newPlot("fig-bode", curves(f.subjects, "H"), layout("Torque transfer |H|", "|H| (dB)"));
      Plotly.newPlot("fig-impedance", curves(f.subjects, "Z"), layout("Apparent impedance |Z|", "|Z| (dB re 1 N m s/rad)"));
    }
  } else if (j.kind === "pareto" && result.fronts) {
    const traces = result.fronts.map(c => ({x: c.points.map(p => p.x), y: c.points.map(p => p.y),
                                            mode: "markers+lines", name: c.controller}));
    Plotly.newPlot("fig-front", traces, {title: {text: "Trade-off fronts"}, xaxis: {title: {text: result.x}},
                                         yaxis: {title: {text: result.y}}});
  }
}
async function compare() {
  const ids = Array.from(document.querySelectorAll("#job-list input:checked")).map(i => i.value);
  if (ids.length < 2) { say("tick two or more finished analyze or solve jobs to compare", true); return; }
  const bode = [], imp = [];
  for (const id of ids) {
    const f = await api("/api/jobs/" + id + "/figures.json");
    bode.push(...curves(f.subjects, "H", "job " + id + ": ")); imp.push(...curves(f.subjects, "Z", "job " + id + ": "));
  }
  document.getElementById("compare-view").hidden = false;
  Plotly.newPlot("fig-compare-bode", bode, layout("Torque transfer |H|", "|H| (dB)"));
  Plotly.newPlot("fig-compare-impedance", imp, layout("Apparent impedance |Z|", "|Z| (dB)"));
}
document.getElementById("upload-form").addEventListener("submit", upload);
document.getElementById("job-form").addEventListener("submit", submit);
document.getElementById("compare").addEventListener("click", compare);
refreshProblems().then(refreshJobs).catch(e => say(e.message, true));
setInterval(() => refreshJobs().catch(e => say(e.message, true)), 2000);
