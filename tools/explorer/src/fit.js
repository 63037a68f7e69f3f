// The fit panel: the leaf fitted to a measured spectrum (POST /api/invert, which
// runs phyllo.invert with the exact solver), starting from the sliders' leaf; a
// two-face file's faces fitted as one leaf. The
// free parameters are checkboxes from the model's own fit table (GET /api/info:
// invert.models[].parameters, phyllo.invert.parameters as it is); the result is a
// table of fitted values with one standard deviation, the RMS, and the fitted leaf
// applied to the sliders (undone by one button).

import { ApiError, post } from "./api.js";
import { el, formatNumber } from "./controls.js";

const UPLOAD = "upload";

// A value and its standard deviation to the sd's second significant digit:
// "37.3 ± 1.2", "0.00773 ± 0.00011"; the value alone where there is no sd.
export function withSd(v, sd) {
  if (sd === null || sd === undefined || !Number.isFinite(sd) || sd <= 0) {
    return { value: formatNumber(v), sd: sd === 0 ? "0" : "not determined" };
  }
  const decimals = Math.min(12, Math.max(0, 1 - Math.floor(Math.log10(sd))));
  return { value: v.toFixed(decimals), sd: sd.toFixed(decimals) };
}

export class FitPanel {
  // `inputs()` gives the start leaf and the instrument ({leaf, source, incidence});
  // `onFitted(answer, measured)` applies a fit (measured: {id} of a shipped
  // spectrum, or {upload: name}); `onRestore(leaf)` puts the start leaf back;
  // `onError(message)` shows a refusal next to the panel (null clears it).
  constructor(els, { info, inputs, onFitted, onRestore, onError, probe }) {
    this.els = els;
    this.table = info.invert;
    this.inputs = inputs;
    this.onFitted = onFitted;
    this.onRestore = onRestore;
    this.onError = onError;
    this.probe = probe;
    this.bodyBytes = info.limits.body_bytes;
    this.model = null;
    this.controller = null;
    this.startLeaf = null;
    this.fitted = null;
    this.applied = false;
    probe.fit = { requests: 0, done: 0, errors: 0, busy: false };
    for (const m of info.measured) els.measured.append(new Option(m.name, m.id));
    els.measured.append(new Option("a CSV file...", UPLOAD));
    els.measured.addEventListener("change", () => this.showFile());
    this.showFile();
    const lim = this.table.limits;
    els.limits.textContent =
      `at most ${lim.free} free parameters and ${lim.wavelengths} wavelengths ` +
      `(by default the measured ones in the model's grid, thinned), one start, ` +
      `${lim.seconds} s`;
    els.run.addEventListener("click", () => (this.controller ? this.stop() : this.fit()));
    els.toggle.addEventListener("click", () => this.toggleApplied());
    if (this.table.unavailable) {
      els.run.disabled = true;
      onError(this.table.unavailable);
    }
  }

  showFile() {
    this.els.fileRow.hidden = this.els.measured.value !== UPLOAD;
  }

  // The measured panel's choice, followed unless a file is chosen here.
  followMeasured(id) {
    const shipped = [...this.els.measured.options].some((o) => o.value === id && id !== UPLOAD);
    if (shipped && this.els.measured.value !== UPLOAD) this.els.measured.value = id;
  }

  // The checkboxes of `model`'s fit parameters, its default free set ticked (the
  // ticks kept while the model stays the same).
  setModel(model) {
    if (model === this.model) return;
    this.model = model;
    const entry = this.table.models[model];
    const box = this.els.free;
    box.replaceChildren();
    for (const p of entry.parameters) {
      const id = `fit-free-${p.key}`;
      const input = el("input", { type: "checkbox", id, value: p.key });
      input.checked = entry.default_free.includes(p.key);
      const unit = p.unit && p.unit !== "-" ? ` ${p.unit}` : "";
      const title = `${p.meaning}; bounds ${formatNumber(p.bounds[0])}-${formatNumber(p.bounds[1])}${unit}` +
        (p.geometry ? "; the solver's geometry: each change prepares it again, a slower fit" : "");
      box.append(
        el("label", { for: id, class: p.geometry ? "geometry" : "", title },
          input, el("span", { class: "key", text: p.key })),
      );
    }
    this.clearResult();
  }

  freeKeys() {
    return [...this.els.free.querySelectorAll("input:checked")].map((i) => i.value);
  }

  async body() {
    const { leaf, source, incidence } = this.inputs();
    const body = { leaf, free: this.freeKeys(), source, incidence };
    // "": every face the spectrum has (a one-face spectrum: lit on its adaxial side).
    if (this.els.side.value) body.side = this.els.side.value;
    const choice = this.els.measured.value;
    if (choice !== UPLOAD) return { body: { ...body, measured: choice }, measured: { id: choice } };
    const file = this.els.file.files[0];
    if (!file) throw new ApiError("invalid csv: no file chosen (allowed: a measured CSV file)", 0);
    const limit = this.bodyBytes;
    if (limit && file.size > limit) {
      throw new ApiError(`invalid csv: ${file.name} has ${file.size} bytes (allowed: at most ${limit} bytes)`, 0);
    }
    const text = await file.text();
    return { body: { ...body, csv: text, filename: file.name }, measured: { upload: file.name } };
  }

  setBusy(busy) {
    const els = this.els;
    this.probe.fit.busy = busy;
    els.run.textContent = busy ? "Stop" : "Fit";
    els.panel.classList.toggle("busy", busy);
    clearInterval(this.ticker);
    els.busy.hidden = !busy;
    if (busy) {
      const t0 = performance.now();
      const tick = () => {
        els.busy.textContent = `fitting... ${((performance.now() - t0) / 1000).toFixed(0)} s`;
      };
      tick();
      this.ticker = setInterval(tick, 500);
    }
  }

  stop() {
    this.controller?.abort();
  }

  async fit() {
    let request;
    try {
      request = await this.body();
    } catch (e) {
      this.onError(e.message);
      return;
    }
    const mine = new AbortController();
    this.controller = mine;
    this.onError(null);
    this.setBusy(true);
    this.probe.fit.requests++;
    this.probe.fit.lastBody = request.body;
    const t0 = performance.now();
    try {
      const answer = await post("api/invert", request.body, { signal: mine.signal });
      this.probe.fit.ms = performance.now() - t0;
      this.probe.fit.done++;
      this.probe.fit.answer = answer;
      this.startLeaf = { ...request.body.leaf };
      this.fitted = { answer, measured: request.measured };
      this.showResult(answer);
      this.applied = true;
      this.onFitted(answer, request.measured);
      this.showToggle();
    } catch (e) {
      if (mine.signal.aborted) {
        this.onError(null);
        this.els.note.textContent = "stopped";
        return;
      }
      this.probe.fit.errors++;
      this.onError(e instanceof ApiError ? e.message : String(e));
    } finally {
      this.controller = null;
      this.setBusy(false);
    }
  }

  toggleApplied() {
    if (!this.fitted) return;
    if (this.applied) this.onRestore(this.startLeaf);
    else this.onFitted(this.fitted.answer, this.fitted.measured);
    this.applied = !this.applied;
    this.showToggle();
  }

  showToggle() {
    this.els.toggle.textContent = this.applied ? "Back to the start leaf" : "Apply the fitted leaf";
  }

  clearResult() {
    this.fitted = null;
    this.els.result.hidden = true;
    this.els.rows.replaceChildren();
  }

  showResult(a) {
    const els = this.els;
    els.rows.replaceChildren();
    for (const p of a.parameters) {
      const { value, sd } = withSd(p.value, p.uncertainty);
      const unit = p.unit && p.unit !== "-" ? p.unit : "";
      els.rows.append(
        el("tr", { "data-key": p.key, title: p.meaning },
          el("th", { scope: "row", text: p.key }),
          el("td", { class: "num", text: value }),
          el("td", { class: "num", text: `± ${sd}` }),
          el("td", { class: "unit", text: unit + (p.at_bound ? " (at its bound)" : "") })),
      );
    }
    const bands = (rms) => ["reflectance", "transmittance"]
      .filter((q) => rms[q] !== null && rms[q] !== undefined)
      .map((q) => `${q[0].toUpperCase()} ${rms[q].toFixed(4)}`)
      .join(", ");
    const faces = a.results
      .map((r) => `${r.side}, ${r.wavelength_nm.length} wavelengths: ${bands(a.rms_sides[r.side])}`)
      .join("; ");
    els.rms.textContent = `RMS, ${faces}`;
    els.note.textContent =
      (a.converged ? "converged" : `not converged: ${a.message}`) +
      `; ${a.evaluations} spectra solved in ${a.seconds.toFixed(1)} s; ${a.name}`;
    els.note.classList.toggle("warn", !a.converged);
    els.result.hidden = false;
  }
}
