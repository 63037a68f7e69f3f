// The leaf explorer's page: one state (the leaf, the instrument, the measured
// spectrum), controls that change it, and views that redraw from it. The views are
// the spectra (exact solver, live) and the goniophotometer (Monte Carlo in the
// background); the fit panel (the inversion) reads the same state and sets the
// leaf and the measured spectrum to its fit.

import { ApiError, download, getJson, post } from "./api.js";
import { buildParams, numberRow, showError } from "./controls.js";
import { FitPanel } from "./fit.js";
import { GonioView } from "./gonio.js";
import { SpectraView } from "./spectra.js";

const $ = (id) => document.getElementById(id);

// Redraws while a slider moves use a coarser grid when the full one takes longer
// than this (ABM-B, ABM-U over 400-2500 nm); the full grid follows once the input
// has rested for REST_MS.
const PREVIEW_ABOVE_MS = 60;
const REST_MS = 250;
// A new input drops a request in flight for longer than this (the server then stops
// its solve: large lobe exponents make the exact solver slow).
const DROP_AFTER_MS = 1000;

const state = {
  info: null,
  model: null, // the model's entry of /api/info
  preset: "",
  leaf: {},
  leafSource: "",
  source: "disk",
  incidence: 8,
  wavelengths: "",
  measured: null,
  // An uploaded spectrum a fit drew on: {id, name, wavelength_nm, reflectance,
  // transmittance}, its values at the fit's wavelengths.
  uploaded: null,
};

// What the browser test and the status line read: latencies from an input to the
// redrawn curve that reflects it, ms.
const probe = {
  latencies: [],
  roundTrips: [],
  draws: 0,
  requests: 0,
  errors: 0,
  lastSolveMs: null,
  rms: null,
  ready: false,
  valid: false,
  // No spectrum request in flight, waiting, or due after a preview.
  idle: () => !inFlight && !pending && restTimer === null,
};
window.explorer = probe;

let inputSeq = 0;
const inputTimes = new Map();
let inFlight = false;
let pending = false;
let lastInputAt = 0;
let fullMs = 0;
let restTimer = null;
let drawnSeq = -1;
let controller = null;
let sentAt = 0;

function fieldNames() {
  return [...Object.keys(state.leaf), "wavelengths", "incidence", "source", "side"];
}

function spectrumBody(preview) {
  const body = {
    leaf: state.leaf,
    side: "both",
    source: state.source,
    incidence: state.incidence,
    estimator: "exact",
  };
  const w = preview ?? state.wavelengths.trim();
  if (w) body.wavelengths = w;
  return body;
}

// A coarser START:END:STEP grid for previews, or null where there is none.
function previewGrid() {
  const text = state.wavelengths.trim() || state.model.default_wavelengths || "";
  const m = /^\s*([\d.]+):([\d.]+):([\d.]+)\s*$/.exec(text);
  if (!m) return null;
  const [a, b, s] = m.slice(1).map(Number);
  const k = Math.min(16, Math.max(2, Math.ceil(fullMs / 15)));
  if ((b - a) / (s * k) < 16) return null;
  return `${a}:${b}:${s * k}`;
}

function inputChanged() {
  inputSeq++;
  inputTimes.set(inputSeq, performance.now());
  lastInputAt = performance.now();
  requestSpectrum();
  gonio.inputsChanged();
}

function requestSpectrum() {
  if (inFlight) {
    pending = true;
    if (performance.now() - sentAt > DROP_AFTER_MS) controller?.abort();
    return;
  }
  const now = performance.now();
  const live = now - lastInputAt < REST_MS;
  const preview = live && fullMs > PREVIEW_ABOVE_MS ? previewGrid() : null;
  clearTimeout(restTimer);
  restTimer = preview
    ? setTimeout(() => {
        restTimer = null;
        requestSpectrum();
      }, REST_MS)
    : null;
  sendSpectrum(preview);
}

async function sendSpectrum(preview) {
  inFlight = true;
  pending = false;
  const seq = inputSeq;
  const t0 = performance.now();
  sentAt = t0;
  probe.requests++;
  const body = spectrumBody(preview);
  probe.lastBody = body;
  const mine = new AbortController();
  controller = mine;
  const slow = setTimeout(() => {
    $("spectra-note").textContent = "solving... (large lobe exponents make the exact solver slow)";
  }, 500);
  try {
    const json = await post("api/spectrum", body, { signal: mine.signal });
    const ms = performance.now() - t0;
    probe.roundTrips.push(ms);
    if (!preview) fullMs = ms;
    probe.lastSolveMs = ms;
    showError(fieldNames(), null, "general");
    probe.valid = seq === inputSeq;
    drawnSeq = seq;
    spectra.setSpectrum(json);
    probe.wavelengths = json.results[0].wavelength_nm.length;
    probe.preview = Boolean(preview);
    $("spectra-note").textContent = preview
      ? `preview every ${preview.split(":")[2]} nm (the full grid when you stop)`
      : `exact solver, ${json.results[0].wavelength_nm.length} wavelengths, ${ms.toFixed(0)} ms`;
    $("spectra-view").classList.remove("stale");
    showRms();
    if (probe.valid) gonio.inputsAccepted();
  } catch (e) {
    if (mine.signal.aborted) return;
    probe.errors++;
    probe.valid = false;
    $("spectra-view").classList.add("stale");
    showError(fieldNames(), e instanceof ApiError ? e.message : String(e), "general");
    for (const s of [...inputTimes.keys()]) if (s <= seq) inputTimes.delete(s);
  } finally {
    clearTimeout(slow);
    inFlight = false;
    if (pending) requestSpectrum();
  }
}

// The draw hook: every input up to the one drawn has its latency.
function onDraw() {
  const now = performance.now();
  for (const [s, t] of inputTimes) {
    if (s <= drawnSeq) {
      probe.latencies.push(now - t);
      inputTimes.delete(s);
    }
  }
  probe.draws++;
}

function showRms() {
  const r = spectra.rms();
  probe.rms = r;
  const m = state.measured;
  const face = (side) => {
    const f = r[side];
    const bands = ["reflectance", "transmittance"]
      .filter((q) => f[q] !== null)
      .map((q) => `${q[0].toUpperCase()} ${f[q].toFixed(4)}`)
      .join(", ");
    return `${side}, ${f.n} wavelengths: ${bands}`;
  };
  $("rms").textContent = !m
    ? ""
    : r
      ? "RMS difference, " + ["adaxial", "abaxial"].filter((s) => r[s]).map(face).join("; ")
      : "no wavelength of the model's inside the measured range";
}

function setLeaf(leaf, sourceText) {
  state.leaf = { ...leaf };
  state.model = state.info.models.find((m) => m.name === leaf.model);
  state.leafSource = sourceText;
  $("model").value = leaf.model;
  $("leaf-source").textContent = sourceText;
  $("wavelengths").placeholder = state.model.default_wavelengths ?? "";
  const range = state.model.wavelength_range_nm;
  if (range) {
    $("gonio-wavelength").min = String(range[0]);
    $("gonio-wavelength").max = String(range[1]);
  }
  buildParams($("params"), state.model, state.leaf, (key, value) => {
    state.leaf[key] = value;
    $("preset").value = "";
    inputChanged();
  });
  fit.setModel(leaf.model);
  showError(fieldNames(), null, "general");
}

function selectPreset(name) {
  const p = state.info.presets.find((x) => x.name === name);
  state.preset = name;
  $("preset").value = name;
  $("leaf-file").value = "";
  setLeaf(p.leaf, p.source);
}

async function loadLeafFile(file) {
  const text = await file.text();
  const body = { text, filename: file.name };
  if (text.trimStart().startsWith("{") && ["abmb", "abmu"].includes(state.model.name)) {
    body.model = state.model.name;
  }
  try {
    const { leaf, filename } = await post("api/leaf", body);
    showError([], null, "leaf-file");
    $("preset").value = "";
    setLeaf(leaf, `from ${filename}`);
    inputChanged();
  } catch (e) {
    showError([], e.message, "leaf-file");
  }
}

async function selectMeasured(id) {
  if (!id) {
    state.measured = null;
  } else if (id === state.uploaded?.id) {
    state.measured = state.uploaded;
  } else {
    state.measured = await getJson(`api/measured/${encodeURIComponent(id)}`);
  }
  const entry = state.info.measured.find((m) => m.id === id);
  $("measured-source").textContent = entry
    ? entry.provenance
    : id
      ? `uploaded, at the fit's ${state.measured.wavelength_nm.length} wavelengths`
      : "";
  spectra.setMeasured(state.measured);
  showRms();
  fit.followMeasured(id);
}

// A fit's answer applied: its leaf on the sliders, its measured spectrum on top.
async function applyFit(answer, measured) {
  $("preset").value = "";
  $("leaf-file").value = "";
  setLeaf(answer.leaf, `fitted to ${answer.name}`);
  let id = measured.id;
  if (measured.upload !== undefined) {
    // Each fitted face's measured values at the fit's wavelengths (the adaxial
    // face as the spectrum's own R and T, the abaxial one beside it).
    const face = (r) => ({ reflectance: r?.measured_reflectance ?? null, transmittance: r?.measured_transmittance ?? null });
    const bySide = Object.fromEntries(answer.results.map((r) => [r.side, r]));
    id = "upload:";
    state.uploaded = {
      id, name: answer.name, wavelength_nm: answer.results[0].wavelength_nm,
      ...face(bySide.adaxial),
      ...(bySide.abaxial ? { abaxial: face(bySide.abaxial) } : {}),
    };
    let option = [...$("measured").options].find((o) => o.value === id);
    if (!option) $("measured").append((option = new Option("", id)));
    option.textContent = `${answer.name} (uploaded)`;
  }
  $("measured").value = id;
  inputChanged();
  await selectMeasured(id);
}

function restoreLeaf(leaf) {
  $("preset").value = "";
  setLeaf(leaf, "the fit's start leaf");
  inputChanged();
}

async function downloadCsv() {
  try {
    const text = await post("api/spectrum", { ...spectrumBody(null), format: "csv" }, { as: "text" });
    showError([], null, "downloads");
    download(text, "spectrum.csv", "text/csv");
  } catch (e) {
    showError([], e.message, "downloads");
  }
}

async function downloadToml() {
  try {
    const text = await post("api/leaf/toml", { leaf: state.leaf }, { as: "text" });
    showError([], null, "downloads");
    download(text, "leaf.toml", "application/toml");
  } catch (e) {
    showError([], e.message, "downloads");
  }
}

let spectra;
let gonio;
let fit;

async function init() {
  const info = await getJson("api/info");
  state.info = info;
  for (const m of info.models) {
    $("model").append(new Option(m.name, m.name));
  }
  $("preset").append(new Option("(changed or from a file)", ""));
  for (const p of info.presets) $("preset").append(new Option(`${p.name} (${p.model})`, p.name));
  for (const s of info.instrument.sources) $("source").append(new Option(s, s));
  $("source").value = state.source = info.instrument.default_source;
  for (const m of info.measured) $("measured").append(new Option(m.name, m.id));
  if (!info.measured.length) $("measured-source").textContent = "no measured spectra in this installation";

  spectra = new SpectraView($("spectra-plot"), { onDraw });
  const g = info.limits.gonio;
  const choices = [1e4, 1e5, 1e6, 1e7, 1e8].filter((n) => n <= g.max_rays);
  gonio = new GonioView(
    {
      view: $("gonio-view"), on: $("gonio-on"), wavelength: $("gonio-wavelength"),
      side: $("gonio-side"), rays: $("gonio-rays"), stop: $("gonio-stop"),
      progress: $("gonio-progress"), status: $("gonio-status"), plot: $("gonio-plot"),
    },
    {
      inputs: () => ({ leaf: state.leaf, source: state.source, incidence: state.incidence }),
      // The run waits for the spectrum to accept the same inputs.
      valid: () => probe.valid,
      onError: (message) => showError([], message, "gonio"),
      raysChoices: choices,
      defaultRays: g.default_rays,
    },
  );

  fit = new FitPanel(
    {
      panel: $("fit-panel"), measured: $("fit-measured"), fileRow: $("fit-file-row"),
      file: $("fit-file"), side: $("fit-side"), free: $("fit-free"), run: $("fit-run"),
      busy: $("fit-busy"), limits: $("fit-limits"), result: $("fit-result"),
      rows: $("fit-rows"), rms: $("fit-rms"), note: $("fit-note"), toggle: $("fit-toggle"),
    },
    {
      info,
      inputs: () => ({ leaf: state.leaf, source: state.source, incidence: state.incidence }),
      onFitted: (answer, measured) => {
        applyFit(answer, measured).catch((e) => showError([], e.message, "fit"));
      },
      onRestore: restoreLeaf,
      onError: (message) => showError([], message, "fit"),
      probe,
    },
  );

  const inc = { ...info.instrument.incidence_deg, key: "incidence" };
  state.incidence = inc.default;
  numberRow($("incidence-row"), "incidence", inc, inc.default, (v) => {
    state.incidence = v;
    inputChanged();
  });

  $("model").addEventListener("change", () => {
    const first = info.presets.find((p) => p.model === $("model").value);
    selectPreset(first.name);
    inputChanged();
  });
  $("preset").addEventListener("change", () => {
    if (!$("preset").value) return;
    selectPreset($("preset").value);
    inputChanged();
  });
  $("leaf-file").addEventListener("change", () => {
    const f = $("leaf-file").files[0];
    if (f) loadLeafFile(f);
  });
  $("source").addEventListener("change", () => {
    state.source = $("source").value;
    inputChanged();
  });
  $("wavelengths").addEventListener("change", () => {
    state.wavelengths = $("wavelengths").value;
    inputChanged();
  });
  $("measured").addEventListener("change", () => selectMeasured($("measured").value));
  $("download-csv").addEventListener("click", downloadCsv);
  $("download-toml").addEventListener("click", downloadToml);

  selectPreset(info.presets[0].name);
  $("status").textContent = `phyllo ${info.version}`;
  inputChanged();
  probe.ready = true;
}

init().catch((e) => {
  $("status").textContent = `could not start: ${e.message}`;
  throw e;
});

