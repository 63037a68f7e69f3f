// The parameter controls: a slider and a number field per row of the model's own
// parameter table (GET /api/info: models[].parameters, the core's ranges as they
// are), a select per string key, a checkbox per boolean key. The page holds no
// range of its own.

const POSITIONS = 1000;

// How a slider's position in [0, 1] maps onto a parameter's range: logarithmic
// where the range spans more than two decades and starts above zero (thicknesses),
// cubic where it starts at zero (contents, lobe exponents: fine steps near the
// small values leaves have), linear otherwise (refractive indices, fractions).
export function scaleFor(p) {
  const lo = p.min, hi = p.max;
  if (lo > 0 && hi / lo > 100) {
    const a = Math.log(lo), b = Math.log(hi);
    return {
      name: "logarithmic",
      toValue: (s) => Math.exp(a + s * (b - a)),
      toPosition: (v) => (Math.log(Math.max(v, lo)) - a) / (b - a),
    };
  }
  if (lo === 0) {
    return {
      name: "cubic",
      toValue: (s) => hi * s * s * s,
      toPosition: (v) => Math.cbrt(Math.max(v, 0) / hi),
    };
  }
  return {
    name: "linear",
    toValue: (s) => lo + s * (hi - lo),
    toPosition: (v) => (v - lo) / (hi - lo),
  };
}

// A slider's value: four significant digits, kept inside the range (the lower end
// left out where the table excludes it).
function snap(p, v) {
  let x = Number(v.toPrecision(4));
  if (x > p.max) x = p.max;
  if (p.max_inclusive === false && x >= p.max) {
    x = Number((p.max - (p.max - p.min) / POSITIONS).toPrecision(4));
  }
  if (x < p.min || (x === p.min && !p.min_inclusive)) x = v;
  return x;
}

export function formatNumber(v) {
  if (!Number.isFinite(v)) return String(v);
  const a = Math.abs(v);
  if (a !== 0 && (a < 1e-3 || a >= 1e5)) return v.toExponential(3).replace(/\.?0+e/, "e");
  return String(Number(v.toPrecision(6)));
}

/** An element with attributes (`class`, `text` for its text, others as they are) and children. */
export function el(tag, attrs = {}, ...children) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (k === "class") e.className = v;
    else if (k === "text") e.textContent = v;
    else e.setAttribute(k, v);
  }
  e.append(...children);
  return e;
}

function rangeText(p) {
  const lo = `${p.min_inclusive ? "[" : "("}${formatNumber(p.min)}`;
  const hi = p.max_inclusive === false ? ")" : "]";
  return `${lo}, ${formatNumber(p.max)}${hi}`;
}

// One slider-and-number row; `onChange(value)` on every input.
export function numberRow(container, id, p, value, onChange) {
  const scale = scaleFor(p);
  const unit = p.unit && p.unit !== "-" ? p.unit : "";
  const slider = el("input", {
    type: "range", id: `${id}-range`, min: "0", max: String(POSITIONS), step: "1",
    "aria-label": `${p.key} slider (${scale.name})`,
  });
  const number = el("input", {
    type: "number", id, step: "any", min: String(p.min), max: String(p.max),
    "aria-describedby": `${id}-meaning`,
  });
  const row = el(
    "div", { class: "param", "data-key": p.key },
    el("label", { for: id, title: p.meaning }, el("span", { class: "key", text: p.key }),
      unit ? el("span", { class: "unit", text: ` ${unit}` }) : ""),
    slider, number,
    el("span", { class: "range", text: rangeText(p), title: `allowed (${scale.name} slider)` }),
    el("p", { class: "meaning", id: `${id}-meaning`, text: p.meaning }),
    el("p", { class: "field-error", "data-for": p.key }),
  );
  container.append(row);
  const setPosition = (v) => {
    slider.value = String(Math.round(POSITIONS * Math.min(1, Math.max(0, scale.toPosition(v)))));
  };
  const set = (v) => {
    number.value = Number.isFinite(v) ? String(v) : "";
    if (Number.isFinite(v)) setPosition(v);
  };
  set(value);
  slider.addEventListener("input", () => {
    const v = snap(p, scale.toValue(Number(slider.value) / POSITIONS));
    number.value = String(v);
    onChange(v);
  });
  number.addEventListener("input", () => {
    if (number.value.trim() === "") return;
    const v = Number(number.value);
    if (Number.isFinite(v)) setPosition(v);
    onChange(v);
  });
  return { row, slider, number, set };
}

export function choiceRow(container, id, key, choices, value, onChange) {
  const select = el("select", { id });
  for (const c of choices) select.append(el("option", { value: c, text: c }));
  select.value = value ?? choices[0];
  select.addEventListener("change", () => onChange(select.value));
  container.append(
    el("div", { class: "param choice", "data-key": key },
      el("label", { for: id, text: key }), select,
      el("p", { class: "field-error", "data-for": key })),
  );
  return select;
}

export function flagRow(container, id, key, value, onChange) {
  const box = el("input", { type: "checkbox", id });
  box.checked = Boolean(value);
  box.addEventListener("change", () => onChange(box.checked));
  container.append(
    el("div", { class: "param flag", "data-key": key },
      el("label", { for: id }, box, ` ${key}`),
      el("p", { class: "field-error", "data-for": key })),
  );
  return box;
}

// The parameter rows of `model` for `leaf`; `onChange(key, value)`.
export function buildParams(container, model, leaf, onChange) {
  container.replaceChildren();
  const rows = {};
  for (const p of model.parameters) {
    rows[p.key] = numberRow(container, `p-${p.key}`, p, leaf[p.key], (v) => onChange(p.key, v));
  }
  for (const [key, choices] of Object.entries(model.choices)) {
    rows[key] = choiceRow(container, `p-${key}`, key, choices, leaf[key], (v) => onChange(key, v));
  }
  for (const key of model.flags) {
    rows[key] = flagRow(container, `p-${key}`, key, leaf[key] ?? true, (v) => onChange(key, v));
  }
  return rows;
}

// The field a core message names, if it is one of `fields`: "invalid
// chlorophyll_ug_cm2: ..." (the wavelengths field for "invalid wavelengths_nm",
// the incidence field for "invalid incidence_deg"), "Leaf(): missing key `ob`",
// "Leaf(): sieve: ..." (a reader's message: the source, then the key).
export function fieldOf(message, fields) {
  const m =
    /^invalid ([A-Za-z0-9_]+)/.exec(message) ||
    /(?:missing|unknown) (?:field|key) `([A-Za-z0-9_]+)`/.exec(message) ||
    /^[^:]*: ([A-Za-z0-9_]+): /.exec(message);
  if (!m) return null;
  let name = m[1];
  if (name.startsWith("wavelength")) name = "wavelengths";
  else if (name.startsWith("incidence")) name = "incidence";
  return fields.includes(name) ? name : null;
}

// Show `message` (or nothing, if null) next to the field it names among `fields`,
// else at `fallback`; every other error place of `fields` and `fallback` cleared.
export function showError(fields, message, fallback) {
  const field = message ? fieldOf(message, fields) ?? fallback : null;
  for (const name of [...fields, fallback]) {
    for (const p of document.querySelectorAll(`.field-error[data-for="${name}"]`)) {
      p.textContent = name === field ? message : "";
    }
    const row = document.querySelector(`.param[data-key="${name}"]`) ??
      document.querySelector(`[data-field="${name}"]`);
    const input = row?.querySelector("input[type=number], input[type=text], select");
    if (input) {
      if (name === field) input.setAttribute("aria-invalid", "true");
      else input.removeAttribute("aria-invalid");
    }
  }
  return field;
}
