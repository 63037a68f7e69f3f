// Drives the leaf explorer in headless Chromium (Debian's /usr/bin/chromium through
// playwright-core; no browser download) and prints one JSON object of what it saw,
// which tests/python/test_serve_browser.py checks.
//
//   node test/browser.mjs URL OUT_DIR FILES_DIR
//
// OUT_DIR receives the screenshots (explorer.png, fit.png) and the downloads
// (spectrum.csv, leaf.toml); FILES_DIR holds the files to upload: good.toml,
// bad.toml, sample.json (a reference ABM-U sample file), measured.csv (a measured
// spectrum for the fit panel).

import { chromium } from "playwright-core";
import { join } from "node:path";

const [url, outDir, filesDir] = process.argv.slice(2);
const CHROMIUM = process.env.CHROMIUM ?? "/usr/bin/chromium";
const FLAGS = [
  "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
  "--disable-background-networking", "--disable-component-update", "--disable-sync",
];

const report = { steps: {}, console: [], pageErrors: [], deliberate400: 0 };
const browser = await chromium.launch({ executablePath: CHROMIUM, args: FLAGS });
const context = await browser.newContext({ viewport: { width: 1400, height: 1000 }, acceptDownloads: true });
const page = await context.newPage();
page.on("console", (m) => {
  if (m.type() === "error" || m.type() === "warning") {
    report.console.push({ type: m.type(), text: m.text(), url: m.location().url });
  }
});
page.on("pageerror", (e) => report.pageErrors.push(String(e)));
page.setDefaultTimeout(15000);

const probe = () => page.evaluate(() => ({ ...window.explorer, idle: window.explorer.idle() }));
const draws = async () => (await probe()).draws;
const settled = (after) =>
  page.waitForFunction((n) => window.explorer.idle() && window.explorer.draws > n, after);
const idle = () => page.waitForFunction(() => window.explorer.idle());
const canvasHash = (sel) =>
  page.evaluate((sel) => {
    const c = document.querySelector(`${sel} canvas`);
    const d = c.getContext("2d").getImageData(0, 0, c.width, c.height).data;
    let h = 2166136261;
    for (let i = 0; i < d.length; i += 4) {
      h ^= d[i] * 3 + d[i + 1] * 5 + d[i + 2] * 7;
      h = Math.imul(h, 16777619);
    }
    return h >>> 0;
  }, sel);
const text = (sel) => page.locator(sel).first().textContent();
const errorAt = (field) => text(`.field-error[data-for="${field}"]`);
const gonioDone = () =>
  page.waitForFunction(() => /rays in/.test(document.getElementById("gonio-status").textContent), null, { timeout: 30000 });

// A change of `action` that must redraw the spectra: the canvas before and after.
async function redraws(action) {
  await idle();
  const before = await canvasHash("#spectra-plot");
  const n = await draws();
  await action();
  await settled(n);
  return { before, after: await canvasHash("#spectra-plot"), wavelengths: (await probe()).wavelengths };
}

async function step(name, fn) {
  try {
    report.steps[name] = await fn();
  } catch (e) {
    report.steps[name] = { failed: String(e.stack || e) };
  }
}

await page.goto(url);
await page.waitForFunction(() => window.explorer?.ready && window.explorer.draws > 0);
await idle();
await step("gonio_first", async () => {
  await gonioDone();
  return { status: await text("#gonio-status"), progress: await page.locator("#gonio-progress").evaluate((e) => e.value) };
});

await step("slider", async () => {
  const slider = page.locator("#p-chlorophyll_ug_cm2-range");
  const before = await page.inputValue("#p-chlorophyll_ug_cm2");
  const r = await redraws(async () => {
    await slider.focus();
    for (let i = 0; i < 20; i++) await page.keyboard.press("ArrowRight");
  });
  return { ...r, valueBefore: before, valueAfter: await page.inputValue("#p-chlorophyll_ug_cm2") };
});

await step("latency_abm97", async () => {
  const slider = page.locator("#p-eta_m-range");
  await slider.focus();
  const start = (await probe()).latencies.length;
  for (let i = 0; i < 40; i++) {
    const n = await draws();
    await page.keyboard.press(i % 2 ? "ArrowLeft" : "ArrowRight");
    await settled(n);
    await page.waitForTimeout(20);
  }
  return { latencies: (await probe()).latencies.slice(start) };
});

await step("latency_drag_abm97", async () => {
  // 50 inputs a second for a second, as a dragged slider sends them (chlorophyll:
  // absorption only; the solver's time grows with the lobe exponents instead).
  const slider = page.locator("#p-chlorophyll_ug_cm2-range");
  await slider.focus();
  const start = (await probe()).latencies.length;
  for (let i = 0; i < 50; i++) {
    await page.keyboard.press("ArrowRight");
    await page.waitForTimeout(20);
  }
  await idle();
  await page.waitForTimeout(100);
  const p = await probe();
  return { latencies: p.latencies.slice(start) };
});

await step("number_field_error", async () => {
  await idle();
  const n0 = (await probe()).errors;
  await page.fill("#p-chlorophyll_ug_cm2", "400");
  await page.waitForFunction((n) => window.explorer.errors > n && window.explorer.idle(), n0);
  report.deliberate400++;
  const shown = await errorAt("chlorophyll_ug_cm2");
  const invalid = await page.getAttribute("#p-chlorophyll_ug_cm2", "aria-invalid");
  const r = await redraws(() => page.fill("#p-chlorophyll_ug_cm2", "30"));
  return { shown, invalid, cleared: await errorAt("chlorophyll_ug_cm2"), ...r };
});

await step("choice", () => redraws(() => page.selectOption("#p-chlorophyll_sac", "prospect")));
await step("source", () => redraws(() => page.selectOption("#source", "collimated")));
await step("incidence_slider", async () => {
  const r = await redraws(async () => {
    await page.locator("#incidence-range").focus();
    for (let i = 0; i < 100; i++) await page.keyboard.press("ArrowRight");
  });
  return { ...r, value: await page.inputValue("#incidence") };
});
await step("incidence_error", async () => {
  await idle();
  const n0 = (await probe()).errors;
  await page.fill("#incidence", "90");
  await page.waitForFunction((n) => window.explorer.errors > n && window.explorer.idle(), n0);
  report.deliberate400++;
  const shown = await errorAt("incidence");
  const r = await redraws(() => page.fill("#incidence", "20"));
  return { shown, cleared: await errorAt("incidence"), ...r };
});
await step("wavelengths", async () => {
  const r = await redraws(async () => {
    await page.fill("#wavelengths", "450:650:10");
    await page.press("#wavelengths", "Enter");
  });
  const n0 = (await probe()).errors;
  await page.fill("#wavelengths", "300:700:5");
  await page.press("#wavelengths", "Enter");
  await page.waitForFunction((n) => window.explorer.errors > n && window.explorer.idle(), n0);
  report.deliberate400++;
  const shown = await errorAt("wavelengths");
  const badBody = (await probe()).lastBody;
  await redraws(async () => {
    await page.fill("#wavelengths", "");
    await page.press("#wavelengths", "Enter");
  });
  return { ...r, shown, badBody, cleared: await errorAt("wavelengths"), restored: (await probe()).wavelengths };
});

await step("measured", async () => {
  const r = await redraws(() => page.selectOption("#measured", "soybean"));
  const p = await probe();
  return { ...r, rms: p.rms, rmsText: await text("#rms"), body: p.lastBody, source: await text("#measured-source") };
});

await step("downloads", async () => {
  await idle();
  const body = (await probe()).lastBody;
  const [csv] = await Promise.all([page.waitForEvent("download"), page.click("#download-csv")]);
  await csv.saveAs(join(outDir, "spectrum.csv"));
  const [toml] = await Promise.all([page.waitForEvent("download"), page.click("#download-toml")]);
  await toml.saveAs(join(outDir, "leaf.toml"));
  return { body, csvName: csv.suggestedFilename(), tomlName: toml.suggestedFilename() };
});

await step("gonio_controls", async () => {
  await gonioDone();
  const out = {};
  await page.fill("#gonio-wavelength", "680");
  await page.waitForFunction(() => /rays in/.test(document.getElementById("gonio-status").textContent) === false);
  await gonioDone();
  out.wavelength = await text("#gonio-status");
  const h0 = await canvasHash("#gonio-plot");
  await page.selectOption("#gonio-side", "abaxial");
  await page.waitForFunction(() => !/rays in/.test(document.getElementById("gonio-status").textContent));
  await gonioDone();
  out.side = await text("#gonio-status");
  out.sideChanged = h0 !== (await canvasHash("#gonio-plot"));
  // A long run, stopped by the button.
  await page.selectOption("#gonio-rays", "10000000");
  await page.waitForFunction(() => / of /.test(document.getElementById("gonio-status").textContent));
  await page.click("#gonio-stop");
  out.stopped = await text("#gonio-status");
  // A long run, dropped when an input changes.
  await page.selectOption("#gonio-rays", "1000000");
  await page.selectOption("#gonio-rays", "10000000");
  await page.waitForFunction(() => / of /.test(document.getElementById("gonio-status").textContent));
  await page.locator("#p-eta_c-range").focus();
  // Every status the input leads to, in order (a loaded machine can read the
  // status after the rest has already ended and a new run begun).
  await page.evaluate(() => {
    const el = document.getElementById("gonio-status");
    window.gonioStatuses = [];
    window.gonioObserver?.disconnect();
    window.gonioObserver = new MutationObserver(() => window.gonioStatuses.push(el.textContent));
    window.gonioObserver.observe(el, { childList: true, characterData: true, subtree: true });
  });
  await page.keyboard.press("ArrowRight");
  out.afterInput = await page.evaluate(() => {
    window.gonioObserver.disconnect();
    return window.gonioStatuses[0] ?? document.getElementById("gonio-status").textContent;
  });
  await page.uncheck("#gonio-on");
  out.off = await text("#gonio-status");
  await page.selectOption("#gonio-rays", "1000000");
  await page.check("#gonio-on");
  await gonioDone();
  out.on = await text("#gonio-status");
  const n0 = (await probe()).errors;
  await page.fill("#gonio-wavelength", "3000");
  await page.waitForFunction(() => document.querySelector('.field-error[data-for="gonio"]').textContent !== "");
  report.deliberate400++;
  out.error = await errorAt("gonio");
  await page.fill("#gonio-wavelength", "550");
  await page.selectOption("#gonio-side", "adaxial");
  await gonioDone();
  out.errorCleared = await errorAt("gonio");
  void n0;
  return out;
});

await step("model_abmb", async () => {
  const r = await redraws(() => page.selectOption("#model", "abmb"));
  await idle();
  const sieve = await page.isChecked("#p-sieve");
  const r2 = await redraws(() => page.uncheck("#p-sieve"));
  const slider = page.locator("#p-protein_g_cm3-range");
  await slider.focus();
  const start = (await probe()).latencies.length;
  for (let i = 0; i < 10; i++) {
    const n = await draws();
    await page.keyboard.press("ArrowRight");
    await settled(n);
  }
  const lat = (await probe()).latencies.slice(start);
  return { ...r, sieve, sieveToggled: r2, params: await page.locator("#params .param").count(), latencies: lat };
});

await step("preset", async () => {
  const r = await redraws(() => page.selectOption("#preset", "corn-0141"));
  return { ...r, model: await page.inputValue("#model") };
});

await step("upload", async () => {
  const out = {};
  out.good = await redraws(() => page.setInputFiles("#leaf-file", join(filesDir, "good.toml")));
  out.goodSource = await text("#leaf-source");
  out.goodModel = await page.inputValue("#model");
  out.goodChlorophyll = await page.inputValue("#p-chlorophyll_ug_cm2");
  await page.setInputFiles("#leaf-file", join(filesDir, "bad.toml"));
  await page.waitForFunction(() => document.querySelector('.field-error[data-for="leaf-file"]').textContent !== "");
  report.deliberate400++;
  out.bad = await errorAt("leaf-file");
  await page.selectOption("#model", "abmb");
  await idle();
  out.sample = await redraws(() => page.setInputFiles("#leaf-file", join(filesDir, "sample.json")));
  out.sampleSource = await text("#leaf-source");
  out.sampleError = await errorAt("leaf-file");
  return out;
});

await step("legend", async () => {
  // uPlot's legend: a click hides a series.
  return redraws(() => page.locator("#spectra-plot .u-legend .u-series").nth(2).click());
});

await step("screenshot", async () => {
  await page.locator("#spectra-plot .u-legend .u-series").nth(2).click();
  await page.selectOption("#preset", "soybean-1997");
  await page.selectOption("#source", "disk");
  await page.fill("#incidence", "8");
  await page.fill("#gonio-wavelength", "550");
  await page.selectOption("#gonio-rays", "10000000");
  await idle();
  await gonioDone();
  await page.evaluate(() => document.activeElement?.blur());
  await page.mouse.move(0, 0);
  await page.waitForTimeout(300);
  const path = join(outDir, "explorer.png");
  await page.screenshot({ path, fullPage: true });
  const box = async (sel) => page.locator(`${sel} canvas`).boundingBox();
  return { path, spectra: await box("#spectra-plot"), gonio: await box("#gonio-plot"), rmsText: await text("#rms") };
});

// A fit: the result table's rows, the RMS and note, and whether the busy indicator
// showed while it ran.
const fitDone = (n) =>
  page.waitForFunction((n) => window.explorer.fit.done + window.explorer.fit.errors > n, n, { timeout: 60000 });
async function runFit() {
  await idle();
  const n = (await probe()).fit.done + (await probe()).fit.errors;
  await page.evaluate(() => {
    window.busySeen = false;
    const busy = document.getElementById("fit-busy");
    new MutationObserver(() => {
      if (!busy.hidden && document.getElementById("fit-run").textContent === "Stop") window.busySeen = true;
    }).observe(busy, { attributes: true, childList: true });
  });
  await page.click("#fit-run");
  await fitDone(n);
  await idle();
  await page.waitForTimeout(200);
  await idle();
  const rows = await page.$$eval("#fit-rows tr", (trs) =>
    trs.map((tr) => [...tr.children].map((c) => c.textContent)));
  const p = await probe();
  return {
    rows, rms: await text("#fit-rms"), note: await text("#fit-note"),
    busySeen: await page.evaluate(() => window.busySeen),
    busyAfter: await page.locator("#fit-busy").isVisible(),
    button: await text("#fit-run"), body: p.fit.lastBody, answer: p.fit.answer,
    error: await errorAt("fit"), measured: await page.inputValue("#measured"),
    leafSource: await text("#leaf-source"),
  };
}

await step("fit_lopex", async () => {
  await page.selectOption("#preset", "soybean-1997");
  await idle();
  await page.selectOption("#measured", "");
  const free = await page.$$eval("#fit-free input", (xs) => xs.map((x) => [x.value, x.checked]));
  const before = await page.inputValue("#p-chlorophyll_ug_cm2");
  const hash = await canvasHash("#spectra-plot");
  await page.selectOption("#fit-measured", "soybean");
  await page.check("#fit-free-ob");
  const out = await runFit();
  return {
    ...out, free, before, after: await page.inputValue("#p-chlorophyll_ug_cm2"),
    ob: await page.inputValue("#p-ob"), redrawn: hash !== (await canvasHash("#spectra-plot")),
    measuredRms: await text("#rms"), leaf: (await probe()).lastBody.leaf,
  };
});

await step("fit_toggle", async () => {
  await page.click("#fit-toggle");
  await idle();
  const restored = await page.inputValue("#p-chlorophyll_ug_cm2");
  const label = await text("#fit-toggle");
  await page.click("#fit-toggle");
  await idle();
  return { restored, label, again: await page.inputValue("#p-chlorophyll_ug_cm2"), labelAgain: await text("#fit-toggle") };
});

await step("fit_error", async () => {
  for (const box of await page.locator("#fit-free input").all()) await box.uncheck();
  const out = await runFit();
  report.deliberate400++;
  await page.check("#fit-free-chlorophyll_ug_cm2");
  return { error: out.error, rowsKept: out.rows.length };
});

await step("fit_upload", async () => {
  await page.selectOption("#model", "abmb");
  await idle();
  const free = await page.$$eval("#fit-free input:checked", (xs) => xs.map((x) => x.value));
  const before = await page.inputValue("#p-chlorophyll_a_g_cm3");
  await page.selectOption("#fit-measured", "upload");
  const fileShown = await page.locator("#fit-file").isVisible();
  await page.setInputFiles("#fit-file", join(filesDir, "measured.csv"));
  const out = await runFit();
  const option = await page.$eval("#measured", (s) => s.selectedOptions[0].textContent);
  const path = join(outDir, "fit.png");
  await page.evaluate(() => document.activeElement?.blur());
  await page.mouse.move(0, 0);
  await page.screenshot({ path, fullPage: true });
  return {
    ...out, free, fileShown, before, after: await page.inputValue("#p-chlorophyll_a_g_cm3"),
    option, source: await text("#measured-source"), measuredRms: await text("#rms"), path,
    spectra: await page.locator("#spectra-plot canvas").boundingBox(),
  };
});

await step("fit_two_faces", async () => {
  await page.selectOption("#model", "dorsiventral");
  await idle();
  await page.selectOption("#fit-measured", "upload");
  await page.selectOption("#fit-side", "");
  await page.setInputFiles("#fit-file", join(filesDir, "two_faces.csv"));
  const out = await runFit();
  return { ...out, measuredRms: await text("#rms"), source: await text("#measured-source") };
});

report.probe = await probe();
await browser.close();
console.log(JSON.stringify(report));
