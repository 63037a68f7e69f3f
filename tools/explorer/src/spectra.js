// The spectra view: adaxial and abaxial reflectance and transmittance (the answer
// of POST /api/spectrum, the JSON of `phyllo spectrum --format json`), and a
// measured spectrum on top (its adaxial face, and an abaxial one where measured)
// with the RMS difference of each measured face from the model's.

import uPlot from "uplot";

export const COLOURS = {
  reflectance: "#1a7f37",
  transmittance: "#1f5fbf",
  measured: "#222222",
  measuredAbaxial: "#8a8a8a",
};

const SERIES = [
  { label: "R adaxial", stroke: COLOURS.reflectance, width: 2 },
  { label: "R abaxial", stroke: COLOURS.reflectance, width: 2, dash: [8, 5] },
  { label: "T adaxial", stroke: COLOURS.transmittance, width: 2 },
  { label: "T abaxial", stroke: COLOURS.transmittance, width: 2, dash: [8, 5] },
  { label: "R measured", stroke: COLOURS.measured, width: 1.75, dash: [2, 3] },
  { label: "T measured", stroke: COLOURS.measured, width: 1.75, dash: [9, 3, 2, 3] },
  { label: "R measured abaxial", stroke: COLOURS.measuredAbaxial, width: 1.75, dash: [2, 3] },
  { label: "T measured abaxial", stroke: COLOURS.measuredAbaxial, width: 1.75, dash: [9, 3, 2, 3] },
];
// The model's columns and the measured ones in the plot's data.
const MEASURED_COLUMNS = 4;

// `measured` linearly interpolated at `w` (nm), null outside its range.
export function interpolate(mw, mv, w) {
  if (w < mw[0] || w > mw[mw.length - 1]) return null;
  let lo = 0, hi = mw.length - 1;
  while (hi - lo > 1) {
    const mid = (lo + hi) >> 1;
    if (mw[mid] <= w) lo = mid;
    else hi = mid;
  }
  if (mw[lo] === w) return mv[lo];
  const f = (w - mw[lo]) / (mw[hi] - mw[lo]);
  return mv[lo] * (1 - f) + mv[hi] * f;
}

// RMS difference of the model's R and T on one side from one measured face
// ({wavelength_nm, reflectance, transmittance}) over the model's wavelengths inside
// the measured range (null for a quantity not measured).
export function rmsDifference(side, m) {
  let n = 0, sr = 0, st = 0;
  const w = side.wavelength_nm;
  // A quantity not measured counts as 0 here and is reported as null.
  for (let i = 0; i < w.length; i++) {
    const r = m.reflectance ? interpolate(m.wavelength_nm, m.reflectance, w[i]) : 0;
    const t = m.transmittance ? interpolate(m.wavelength_nm, m.transmittance, w[i]) : 0;
    if (r === null || t === null) continue;
    sr += (side.reflectance[i] - r) ** 2;
    st += (side.transmittance[i] - t) ** 2;
    n++;
  }
  if (n === 0) return null;
  return {
    n,
    reflectance: m.reflectance ? Math.sqrt(sr / n) : null,
    transmittance: m.transmittance ? Math.sqrt(st / n) : null,
  };
}

// Empty measured columns on the model's wavelengths `w`.
const empty = (w) => Array.from({ length: MEASURED_COLUMNS }, () => w.map(() => null));

export class SpectraView {
  constructor(container, { onDraw } = {}) {
    this.container = container;
    this.sides = {};
    this.measured = null;
    this.onDraw = onDraw;
    const opts = {
      width: Math.max(320, container.clientWidth),
      height: 360,
      scales: {
        x: { time: false },
        y: { range: (u, lo, hi) => [0, Math.min(1, Math.max(0.1, Math.ceil((hi || 0) * 11) / 10))] },
      },
      axes: [
        { label: "wavelength, nm", stroke: "#333" },
        { label: "fraction", stroke: "#333" },
      ],
      series: [{ label: "nm" }, ...SERIES.map((s) => ({ ...s, spanGaps: true, points: { show: false } }))],
      legend: { live: false },
      cursor: { drag: { x: false, y: false } },
      hooks: { draw: [() => this.onDraw?.()] },
    };
    this.plot = new uPlot(opts, [[], ...SERIES.map(() => [])], container);
    new ResizeObserver(() => {
      this.plot.setSize({ width: Math.max(320, container.clientWidth), height: 360 });
    }).observe(container);
  }

  // The answer of POST /api/spectrum.
  setSpectrum(json) {
    this.sides = {};
    for (const r of json.results) this.sides[r.side] = r;
    this.redraw();
  }

  setMeasured(m) {
    this.measured = m;
    this.redraw();
  }

  // The measured faces: {adaxial, abaxial} (each {wavelength_nm, reflectance,
  // transmittance} or absent). A spectrum's own R and T are its adaxial face; its
  // `abaxial` ({reflectance, transmittance}, same wavelengths) the other.
  faces() {
    const m = this.measured;
    if (!m) return {};
    const out = {};
    if (m.reflectance || m.transmittance) out.adaxial = m;
    if (m.abaxial) out.abaxial = { wavelength_nm: m.wavelength_nm, ...m.abaxial };
    return out;
  }

  // The RMS difference of the adaxial face (rms().adaxial the same, rms().abaxial
  // the abaxial face's where measured), null without a measured adaxial face.
  rms() {
    const faces = this.faces();
    const out = {};
    for (const side of ["adaxial", "abaxial"]) {
      if (faces[side] && this.sides[side]) out[side] = rmsDifference(this.sides[side], faces[side]);
    }
    const ad = out.adaxial ?? null;
    return ad || out.abaxial ? { ...(ad ?? {}), ...out } : null;
  }

  redraw() {
    const ad = this.sides.adaxial, ab = this.sides.abaxial;
    const any = ad ?? ab;
    if (!any) return;
    const w = any.wavelength_nm;
    const col = (side, key) => (side ? side[key] : w.map(() => null));
    const model = [w, col(ad, "reflectance"), col(ab, "reflectance"),
      col(ad, "transmittance"), col(ab, "transmittance")];
    let data = model;
    if (this.measured) {
      const m = this.measured;
      const lo = w[0], hi = w[w.length - 1];
      const keep = m.wavelength_nm.map((x, i) => (x >= lo && x <= hi ? i : -1)).filter((i) => i >= 0);
      const mw = keep.map((i) => m.wavelength_nm[i]);
      const values = (v) => keep.map((i) => (v ? v[i] : null));
      const measured = [mw, values(m.reflectance), values(m.transmittance),
        values(m.abaxial?.reflectance), values(m.abaxial?.transmittance)];
      data = mw.length ? uPlot.join([model, measured]) : [...model, ...empty(w)];
    } else {
      data = [...model, ...empty(w)];
    }
    this.plot.setData(data, true);
  }
}
