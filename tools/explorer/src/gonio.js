// The goniophotometer view: BRDF and BTDF in the plane of incidence at one
// wavelength (the paper's Figure 7) from POST /api/gonio, a Monte Carlo run on the
// server that streams its estimate after each chunk of rays. Any change of the
// inputs aborts the request, which the server takes as the end of the run, and a
// new run starts once the inputs have rested.

import uPlot from "uplot";
import { post, readLines } from "./api.js";
import { COLOURS } from "./spectra.js";

const REST_MS = 400;

export class GonioView {
  // `inputs()` gives the request's leaf and instrument; `onError(message)` shows
  // a refusal (null clears it).
  constructor(els, { inputs, valid, onError, raysChoices, defaultRays }) {
    this.els = els;
    this.inputs = inputs;
    this.valid = valid;
    this.onError = onError;
    this.controller = null;
    this.timer = null;
    this.state = "idle";
    this.runs = 0;
    for (const n of raysChoices) {
      const o = document.createElement("option");
      o.value = String(n);
      o.textContent = n.toExponential(0).replace("e+", "e");
      els.rays.append(o);
    }
    els.rays.value = String(defaultRays);
    const opts = {
      width: Math.max(320, els.plot.clientWidth),
      height: 300,
      scales: { x: { time: false, range: [-90, 90] }, y: { range: (u, lo, hi) => [0, Math.max(0.05, (hi || 0) * 1.1)] } },
      axes: [
        { label: "polar angle, degrees (negative: toward the source)", stroke: "#333" },
        { label: "BDF, 1/sr", stroke: "#333" },
      ],
      series: [
        { label: "deg" },
        { label: "BRDF", stroke: COLOURS.reflectance, width: 2 },
        { label: "BTDF", stroke: COLOURS.transmittance, width: 2 },
        { label: "R/π (Lambertian)", stroke: COLOURS.reflectance, width: 1, dash: [3, 4], points: { show: false } },
        { label: "T/π (Lambertian)", stroke: COLOURS.transmittance, width: 1, dash: [3, 4], points: { show: false } },
      ],
      cursor: { drag: { x: false, y: false } },
      legend: { live: false },
    };
    this.plot = new uPlot(opts, [[], [], [], [], []], els.plot);
    new ResizeObserver(() => {
      this.plot.setSize({ width: Math.max(320, els.plot.clientWidth), height: 300 });
    }).observe(els.plot);
    for (const e of [els.wavelength, els.side, els.rays]) {
      e.addEventListener(e.tagName === "SELECT" ? "change" : "input", () => this.inputsChanged());
    }
    els.on.addEventListener("change", () => this.inputsChanged());
    els.stop.addEventListener("click", () => {
      this.cancel();
      this.setStatus("stopped");
    });
  }

  setStatus(text) {
    this.els.status.textContent = text;
  }

  cancel() {
    clearTimeout(this.timer);
    this.timer = null;
    if (this.controller) this.controller.abort();
    this.controller = null;
    this.state = "idle";
    this.els.view.classList.remove("running");
  }

  // The spectrum accepted the current inputs: a run held back for them starts.
  inputsAccepted() {
    if (this.state === "blocked" && this.els.on.checked) this.start();
  }

  // Inputs changed: the run in progress is dropped and one starts after a rest.
  inputsChanged() {
    this.cancel();
    this.els.view.classList.add("stale");
    if (!this.els.on.checked) {
      this.setStatus("off");
      return;
    }
    this.setStatus("waiting for the inputs to rest...");
    this.timer = setTimeout(() => this.start(), REST_MS);
  }

  async start() {
    this.cancel();
    if (!this.valid()) {
      this.state = "blocked";
      this.setStatus("waiting for inputs the spectrum accepts");
      return;
    }
    const controller = new AbortController();
    this.controller = controller;
    this.state = "running";
    this.els.view.classList.add("running");
    this.els.progress.value = 0;
    const body = {
      ...this.inputs(),
      side: this.els.side.value,
      wavelength: Number(this.els.wavelength.value),
      rays: Number(this.els.rays.value),
    };
    this.setStatus("starting...");
    try {
      const response = await post("api/gonio", body, { as: "response", signal: controller.signal });
      this.onError(null);
      await readLines(response, (line) => this.onLine(line, controller));
    } catch (e) {
      if (controller.signal.aborted) return;
      this.state = "error";
      this.setStatus("refused");
      this.onError(e.message);
    } finally {
      if (this.controller === controller) {
        this.controller = null;
        this.els.view.classList.remove("running");
      }
    }
  }

  onLine(line, controller) {
    if (controller.signal.aborted) return;
    if (line.type === "queued") {
      this.setStatus("queued (other runs first)...");
      return;
    }
    this.els.progress.value = line.rays / line.rays_requested;
    const r = line.result;
    const lamb = (x) => r.angle_deg.map(() => x / Math.PI);
    this.plot.setData([r.angle_deg, r.brdf, r.btdf, lamb(r.reflectance), lamb(r.transmittance)]);
    this.els.view.classList.remove("stale");
    const rays = line.rays.toLocaleString("en");
    const totals = `R ${r.reflectance.toFixed(4)}, T ${r.transmittance.toFixed(4)}`;
    if (line.type === "done") {
      this.state = "done";
      this.runs++;
      const why = line.stopped ? `; stopped: ${line.stopped}` : "";
      this.setStatus(`${rays} rays in ${line.elapsed_s.toFixed(2)} s: ${totals}${why}`);
    } else {
      this.setStatus(`${rays} of ${line.rays_requested.toLocaleString("en")} rays: ${totals}`);
    }
  }
}
