// The operator's page: polls the relay's summary (api/summary, see bridge_monitor/live_core.py)
// and shows it. MonitorStatus fields are read by name: every field whose name contains
// "margin" or "flutter_speed" is shown, so fields added to the message appear without a change
// here (UNITS below is the only list, for units; extend it as fields are added).
"use strict";

const POLL_MS = 500;
const UNITS = { zw_margin: "(rad/s)^4", hurwitz_margin: "" };

function unitOf(name) {
  if (name in UNITS) return UNITS[name];
  if (name.endsWith("_mps")) return "m/s";
  if (name.endsWith("_hz")) return "Hz";
  return "";
}

function fmt(x, digits) {
  if (x === null || x === undefined) return "n/a";
  if (typeof x === "boolean") return x ? "yes" : "no";
  const a = Math.abs(x);
  if (a !== 0 && (a < 1e-3 || a >= 1e5)) return x.toExponential(digits - 1);
  return x.toPrecision(digits);
}

function setValue(el, raw, text) {
  el.dataset.value = raw === null || raw === undefined ? "" : String(raw);
  el.textContent = text;
}

function rows(tbody, entries) {
  tbody.textContent = "";
  for (const [name, raw, text] of entries) {
    const tr = document.createElement("tr");
    const th = document.createElement("th");
    th.textContent = name;
    const td = document.createElement("td");
    td.dataset.field = name;
    setValue(td, raw, text);
    tr.append(th, td);
    tbody.append(tr);
  }
}

function makePlot(el, labels, colors) {
  const series = [{ label: "t, s" }];
  labels.forEach((label, i) => series.push({ label, stroke: colors[i], width: 1.5 }));
  const opts = {
    width: Math.max(300, el.clientWidth || 560), height: 220, series,
    scales: { x: { time: false } }, legend: { show: true },
    axes: [{ label: "stamp time, s" }, {}],
  };
  return new uPlot(opts, [[], ...labels.map(() => [])], el);
}

let deckPlot = null;
let sigmaPlot = null;

function render(doc) {
  const w = doc.worst;
  const sec = document.getElementById("worst");
  sec.className = w.level === null ? "level-none" : `level-${w.level}`;
  setValue(document.getElementById("worst-level"), w.level, w.level_name);
  document.getElementById("worst-name").textContent = w.name;
  document.getElementById("worst-message").textContent = w.message;

  const st = doc.status || {};
  setValue(document.getElementById("wind"), doc.mean_wind_mps,
           doc.mean_wind_mps === null ? "n/a" : `${doc.mean_wind_mps.toFixed(2)} m/s`);
  setValue(document.getElementById("sigma"), st.sigma_z_m ?? null,
           st.sigma_z_m == null ? "n/a" : `${fmt(st.sigma_z_m, 4)} m`);
  setValue(document.getElementById("power"), st.total_mean_power_w ?? null,
           st.total_mean_power_w == null ? "n/a" : `${fmt(st.total_mean_power_w, 4)} W`);
  setValue(document.getElementById("power-hp"), st.total_mean_power_hp ?? null,
           st.total_mean_power_hp == null ? "" : `${fmt(st.total_mean_power_hp, 3)} hp`);

  const fields = doc.status_fields || {};
  const names = Object.keys(fields).sort();
  rows(document.querySelector("#margins tbody"),
       names.filter((n) => n.includes("margin")).map((n) =>
         [n, fields[n], fields[n] === null ? "n/a" : `${fmt(fields[n], 4)} ${unitOf(n)}`.trim()]));
  rows(document.querySelector("#flutter-speeds tbody"),
       names.filter((n) => n.includes("flutter_speed") && !n.includes("_std")).map((n) => {
         const std = fields[n.replace(/_mps$/, "_std_mps")];
         const v = fields[n];
         const text = v === null ? "n/a"
           : `${v.toFixed(2)}${std != null ? ` ± ${std.toFixed(2)}` : ""} ${unitOf(n)}`.trim();
         return [n, v, text];
       }));
  rows(document.querySelector("#tendon-power tbody"),
       Object.entries(st.tendon_mean_power_w || {}).map(([c, p]) =>
         [c, p, p === null ? "n/a" : `${fmt(p, 4)} W`]));

  const modes = document.getElementById("modes");
  modes.textContent = "";
  for (const [cable, mode] of Object.entries(doc.tendon_modes || {})) {
    const span = document.createElement("span");
    span.className = `mode mode-${mode}`;
    span.dataset.cable = cable;
    span.dataset.value = mode;
    span.textContent = `${cable} ${mode}`;
    modes.append(span);
  }

  if (deckPlot === null) {
    deckPlot = makePlot(document.getElementById("plot-deck"), ["z_left", "z_right"],
                        ["#1f77b4", "#d62728"]);
    sigmaPlot = makePlot(document.getElementById("plot-sigma"), ["sigma_Z"], ["#2ca02c"]);
  }
  deckPlot.setData([doc.deck.t_s, doc.deck.z_left_m, doc.deck.z_right_m]);
  sigmaPlot.setData([doc.sigma_z.t_s, doc.sigma_z.sigma_z_m]);
  document.getElementById("plot-deck").dataset.points = String(doc.deck.t_s.length);
  document.getElementById("plot-sigma").dataset.points = String(doc.sigma_z.t_s.length);

  const t = doc.t_s === null ? "n/a" : `${doc.t_s.toFixed(2)} s`;
  document.getElementById("updated").textContent =
    `stamp time ${t}, ${doc.messages} messages decoded, updated ${new Date().toISOString()}`;
  document.getElementById("connection").textContent = "live";
}

async function poll() {
  try {
    const r = await fetch("api/summary", { cache: "no-store" });
    render(await r.json());
  } catch (err) {
    document.getElementById("connection").textContent = `no data from the relay (${err})`;
  }
  setTimeout(poll, POLL_MS);
}

poll();
