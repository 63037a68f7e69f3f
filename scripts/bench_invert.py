"""The three goals of phyllo's inversion, measured side by side with PROSPECT-D.

    .venv/bin/python scripts/bench_invert.py [--sections speed,recovery,structure,lopex]
        [--out out/bench-invert.md] [--json out/bench-invert.json]

- **speed**: one ABM-B leaf (LOPEX93 soybean 0116, R and T, 400-2500 nm every 5 nm),
  median of repeated fits after a warm-up, beside PROSPECT-D fitted by
  ``prosail.run_prospect`` + ``scipy.optimize.least_squares`` (N, Cab, Car, Cw, Cm,
  three starts, 1-nm data) in the same run; then a batch of 100 noisy synthetic
  ABM-B spectra fitted in parallel (one call of ``phyllo.invert`` with a list).
- **recovery**: synthetic ABM-B and ABM-U leaves with contents drawn across the
  LOPEX93 ranges, R and T with the Gaussian noise of 10^5 Monte Carlo rays
  (``sqrt(p(1-p)/1e5)``), three ABM-B leaves with the analog estimator's own noise
  of 10^5 rays; errors of the derived chlorophyll and water.
- **structure**: ABM-B truths whose lobe exponents differ from the start leaf's,
  fitted with the default free set and with ``free="structure"``.
- **lopex**: the five shipped LOPEX93 leaves, R and T jointly (corn 0141 with ABM-U,
  the dicots with ABM-B), the default free set and a structural set (lobe
  exponents and the dry matter's parts free), RMS per band beside PROSPECT-D's.

Timings on a shared machine are noisy: compare them as ratios within one run.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import time
from pathlib import Path

import numpy as np

import phyllo
from phyllo.invert import BANDS, invert
from phyllo.invert._params import LeafMaker
from phyllo.measured import lopex

W5 = np.arange(400.0, 2501.0, 5.0)
#: Fits of each kind in the speed section.
REPEATS = 9
W1 = np.arange(400.0, 2501.0, 1.0)

#: PROSPECT-D's free parameters: N, Cab, Car, Cw, Cm; bounds and three starts.
PROSPECT_LO = np.array([1.0, 0.0, 0.0, 0.0005, 0.0005])
PROSPECT_HI = np.array([4.0, 150.0, 40.0, 0.08, 0.05])
PROSPECT_STARTS = (
    (1.5, 40.0, 8.0, 0.010, 0.005),
    (1.2, 20.0, 4.0, 0.005, 0.003),
    (2.2, 70.0, 15.0, 0.020, 0.010),
)

LEAVES = {
    "corn 0141/0142": ("0141-0142", "abmu"),
    "lettuce": ("lettuce", "abmb"),
    "soybean 0116": ("soybean", "abmb"),
    "tomato": ("tomato", "abmb"),
    "walnut": ("walnut", "abmb"),
}

STRUCTURE = {
    "abmb": "chlorophyll_ab_ug_cm2,carotenoids_ug_cm2,water_cm,protein_g_cm2,"
    "cellulose_g_cm2,lignin_g_cm2,cuticle_undulations,epidermis_cell_caps,"
    "palisade_cell_caps,spongy_cell_caps",
    "abmu": "chlorophyll_ab_ug_cm2,carotenoids_ug_cm2,water_cm,protein_g_cm2,"
    "cellulose_g_cm2,lignin_g_cm2,cuticle_undulations,epidermis_cell_caps,"
    "spongy_cell_caps",
}


def band_rms(w, model_r, model_t, r, t):
    out = {}
    for band, (a, b) in BANDS.items():
        sel = (w >= a) & (w <= b)
        out[band] = (
            float(np.sqrt(np.mean((model_r[sel] - r[sel]) ** 2))),
            float(np.sqrt(np.mean((model_t[sel] - t[sel]) ** 2))),
        )
    return out


def prospect_fit(w, r, t):
    """PROSPECT-D fitted to R and T at ``w`` (a subset of 400-2500 at 1 nm)."""
    import prosail
    from scipy.optimize import least_squares

    idx = (w - 400).astype(int)

    def model(x):
        _, rr, tt = prosail.run_prospect(
            x[0], x[1], x[2], 0.0, x[3], x[4], prospect_version="D"
        )
        return rr[idx], tt[idx]

    def fun(x):
        rr, tt = model(x)
        return np.concatenate([rr - r, tt - t])

    t0 = time.perf_counter()
    best = None
    nfev = 0
    for x0 in PROSPECT_STARTS:
        res = least_squares(
            fun, np.array(x0), bounds=(PROSPECT_LO, PROSPECT_HI), x_scale="jac"
        )
        nfev += res.nfev + res.njev * 5
        if best is None or res.cost < best.cost:
            best = res
    seconds = time.perf_counter() - t0
    rr, tt = model(best.x)
    return best.x, rr, tt, seconds, nfev


def machine():
    try:
        cpu = next(
            line.split(":", 1)[1].strip()
            for line in subprocess.run(
                ["lscpu"], capture_output=True, text=True, check=True
            ).stdout.splitlines()
            if line.startswith("Model name")
        )
    except (OSError, subprocess.CalledProcessError, StopIteration):
        cpu = platform.processor() or "unknown"
    return f"{cpu}, {os.cpu_count()} cores, {time.strftime('%Y-%m-%d', time.gmtime())}"


def speed(report, data):
    m = lopex("soybean")
    m5 = m.select(W5)
    invert(m5.select(W5[::20]), model="abmb")  # warm-up: imports, thread pool
    runs = []
    pro = []
    cpu = []
    pcpu = []
    from phyllo.invert import _fit

    # Interleaved, so that both see the same moments of a shared host.
    for _ in range(REPEATS):
        _fit.CACHE.clear()  # every fit prepares its geometry, as a new process would
        c0 = time.process_time()
        f = invert(m5, model="abmb")
        cpu.append(time.process_time() - c0)
        runs.append((f.seconds, f.evaluations))
        c0 = time.process_time()
        *_, s, nfev = prospect_fit(W1, m.reflectance, m.transmittance)
        pcpu.append(time.process_time() - c0)
        pro.append((s, nfev))
    med = statistics.median(s for s, _ in runs)
    pmed = statistics.median(s for s, _ in pro)
    data["speed"] = {
        "abmb_cpu_seconds": cpu,
        "prospect_cpu_seconds": pcpu,
        "abmb_seconds": [s for s, _ in runs],
        "abmb_evaluations": [e for _, e in runs],
        "prospect_seconds": [s for s, _ in pro],
    }
    # A batch: 100 noisy synthetic ABM-B spectra (contents across the LOPEX ranges).
    rng = np.random.default_rng(100)
    leaves = [draw_leaf("abmb", rng) for _ in range(100)]
    spectra = []
    for leaf, _ in leaves:
        r, t = noisy(leaf, W5, rng)
        spectra.append({"wavelength_nm": W5, "reflectance": r, "transmittance": t})
    t0 = time.perf_counter()
    fits = invert(spectra, model="abmb")
    batch = time.perf_counter() - t0
    one = statistics.median(f.seconds for f in fits)
    data["speed"]["batch_seconds"] = batch
    data["speed"]["batch_per_leaf_own_seconds_median"] = one
    report.append("## Speed (goal: one ABM-B leaf under 1 s on 2 cores)\n")
    report.append(
        "LOPEX93 soybean 0116, R and T, 400-2500 nm every 5 nm (421 wavelengths), "
        "default free set; median of 9 fits, each preparing its geometry, after a "
        "warm-up, interleaved with PROSPECT-D's. PROSPECT-D: `prosail.run_prospect` + `least_squares`, 5 free, 3 "
        "starts, 2101 wavelengths, in the same run.\n"
    )
    report.append("| fit | seconds (median of 9; all) | spectra solved |")
    report.append("|---|---|---|")
    report.append(
        f"| phyllo ABM-B (exact solver) | {med:.2f} ({', '.join(f'{s:.2f}' for s, _ in runs)}) "
        f"| {statistics.median(e for _, e in runs):.0f} |"
    )
    report.append(
        f"| PROSPECT-D (prosail) | {pmed:.2f} ({', '.join(f'{s:.2f}' for s, _ in pro)}) "
        f"| {statistics.median(n for _, n in pro):.0f} |"
    )
    report.append("")
    report.append(
        f"CPU time (both cores' seconds, insensitive to other jobs' load): phyllo "
        f"{statistics.median(cpu):.2f} s a fit, PROSPECT-D {statistics.median(pcpu):.2f} "
        f"s (medians); load average during the run {os.getloadavg()[0]:.1f} on "
        f"{os.cpu_count()} cores.\n"
    )
    report.append(
        f"Batch: 100 noisy synthetic ABM-B spectra in one `phyllo.invert` call: "
        f"{batch:.1f} s wall, {batch / 100:.2f} s a leaf ({os.cpu_count()} cores; "
        f"one leaf alone: {med:.2f} s).\n"
    )


def draw_leaf(model, rng):
    """Contents drawn across the LOPEX93 ranges: chlorophyll 10-90 ug/cm^2,
    carotenoids 2-20 ug/cm^2, water 0.005-0.045 cm, dry matter 0.1-0.6 g per cm^3 of
    water (LMA 0.0005-0.027 g/cm^2)."""
    chl = rng.uniform(10, 90)
    car = rng.uniform(2, 20)
    water = rng.uniform(0.005, 0.045)
    dry = water * rng.uniform(0.1, 0.6)
    start = phyllo.Leaf.preset({"abmb": "soybean-0219", "abmu": "corn-0141"}[model])
    truth = {
        "chlorophyll_ab_ug_cm2": chl,
        "carotenoids_ug_cm2": car,
        "water_cm": water,
        "dry_matter_g_cm2": dry,
    }
    return LeafMaker(start).make(truth), truth


def noisy(leaf, w, rng, rays=100_000):
    s = phyllo.spectrum(leaf, wavelengths_nm=w, estimator="exact")["adaxial"]
    r, t = s.reflectance, s.transmittance
    return (
        np.clip(r + rng.normal(0, np.sqrt(r * (1 - r) / rays)), 0, 1),
        np.clip(t + rng.normal(0, np.sqrt(t * (1 - t) / rays)), 0, 1),
    )


def other_lobes(rng):
    """Four lobe exponents unlike the start leaf's, each log-uniform in 2-20."""
    keys = (
        "cuticle_undulations",
        "epidermis_cell_caps",
        "palisade_cell_caps",
        "spongy_cell_caps",
    )
    return {k: float(np.exp(rng.uniform(np.log(2), np.log(20)))) for k in keys}


def recovery(report, data):
    rng = np.random.default_rng(15)
    rows = []
    cases = [("abmb", W5, "gaussian")] * 20 + [("abmu", W5[::2], "gaussian")] * 8
    cases += [("abmb", W5[::2], "analog")] * 3
    cases += [("abmb", W5, "gaussian, other lobes")] * 10
    for model, w, noise in cases:
        leaf, truth = draw_leaf(model, rng)
        if noise.endswith("other lobes"):
            # The truth's structure differs from the start leaf's, which the fit
            # keeps: each lobe exponent drawn log-uniformly in 2-20.
            leaf = leaf.replace(**other_lobes(rng))
        if noise == "analog":
            s = phyllo.spectrum(
                leaf, wavelengths_nm=w, rays=100_000, seed=int(rng.integers(1 << 30))
            )
            r, t = s["adaxial"].reflectance, s["adaxial"].transmittance
        else:
            r, t = noisy(leaf, w, rng)
        f = invert(
            {"wavelength_nm": w, "reflectance": r, "transmittance": t}, model=model
        )
        err = {k: f.derived[k] / truth[k] - 1 for k in truth}
        rows.append((model, noise, truth, err, f.seconds))
        print(
            model,
            noise,
            {k: round(v, 4) for k, v in err.items()},
            round(f.seconds, 2),
            flush=True,
        )
    data["recovery"] = [
        {"model": m, "noise": n, "truth": t, "relative_error": e, "seconds": s}
        for m, n, t, e, s in rows
    ]
    report.append("## Recovery (goal: chlorophyll within 10%, water within 5%)\n")
    report.append(
        "Synthetic leaves, contents drawn uniformly across the LOPEX93 ranges "
        "(chlorophyll 10-90 ug/cm^2, carotenoids 2-20, water 0.005-0.045 cm, dry "
        "matter 0.1-0.6 g per cm^3 of water), the start leaves' structure; R and T "
        "with the noise of 10^5 Monte Carlo rays (Gaussian, sd sqrt(p(1-p)/1e5); "
        "`analog`: the analog estimator's own spectra of 10^5 rays), fitted with the "
        "default free set from the default start. `other lobes`: the truth's lobe "
        "exponents drawn log-uniformly in 2-20 while the fit keeps the start "
        "leaf's (a structure the fit does not know).\n"
    )
    report.append(
        "| model, noise | leaves | chlorophyll: max abs error, mean abs | within 10% | "
        "water: max abs error, mean abs | within 5% | carotenoids mean abs | dry matter mean abs |"
    )
    report.append("|---|---|---|---|---|---|---|---|")
    groups = {}
    for m, n, _, e, _ in rows:
        step = "10" if m == "abmu" or n == "analog" else "5"
        groups.setdefault(f"{m}, {n} (nm step {step})", []).append(e)
    for g, errs in groups.items():
        c = np.abs([e["chlorophyll_ab_ug_cm2"] for e in errs])
        wa = np.abs([e["water_cm"] for e in errs])
        ca = np.abs([e["carotenoids_ug_cm2"] for e in errs])
        dm = np.abs([e["dry_matter_g_cm2"] for e in errs])
        report.append(
            f"| {g} | {len(errs)} | {c.max():.2%}, {c.mean():.2%} | {(c < 0.1).sum()}/{len(c)} | "
            f"{wa.max():.2%}, {wa.mean():.2%} | {(wa < 0.05).sum()}/{len(wa)} | {ca.mean():.1%} | {dm.mean():.1%} |"
        )
    report.append("")


def unknown_structure(report, data):
    """ABM-B truths whose lobe exponents differ from the start leaf's, fitted with
    the default free set (lobes kept) and with ``free="structure"`` (lobes free)."""
    rng = np.random.default_rng(16)
    w = W5[::2]
    rows = []
    for _ in range(5):
        leaf, truth = draw_leaf("abmb", rng)
        lobes = other_lobes(rng)
        r, t = noisy(leaf.replace(**lobes), w, rng)
        m = {"wavelength_nm": w, "reflectance": r, "transmittance": t}
        row = {"lobes": lobes}
        for free in ("default", "structure"):
            f = invert(m, model="abmb", free=free)
            row[free] = {
                "relative_error": {k: f.derived[k] / truth[k] - 1 for k in truth},
                "seconds": f.seconds,
            }
        print(row, flush=True)
        rows.append(row)
    data["unknown_structure"] = rows
    report.append("## Recovery when the structure is unknown\n")
    report.append(
        "Five ABM-B truths as above (10-nm steps) whose four lobe exponents are drawn "
        "log-uniformly in 2-20, while the start leaf keeps soybean-0219's; fitted "
        'with the default free set and with `free="structure"` (the lobes free '
        "too).\n"
    )
    report.append(
        "| free set | chlorophyll: max abs error, mean abs | water: max abs error, "
        "mean abs | seconds a fit (median) |"
    )
    report.append("|---|---|---|---|")
    for free in ("default", "structure"):
        c = np.abs([r[free]["relative_error"]["chlorophyll_ab_ug_cm2"] for r in rows])
        wa = np.abs([r[free]["relative_error"]["water_cm"] for r in rows])
        sec = statistics.median(r[free]["seconds"] for r in rows)
        report.append(
            f"| {free} | {c.max():.1%}, {c.mean():.1%} | {wa.max():.1%}, "
            f"{wa.mean():.1%} | {sec:.1f} |"
        )
    report.append("")


def lopex_fits(report, data):
    out = {}
    for label, (sid, model) in LEAVES.items():
        m = lopex(sid)
        x, pr, pt, ps, _ = prospect_fit(W1, m.reflectance, m.transmittance)
        i5 = (W5 - 400).astype(int)
        entry = {
            "prospect": {
                "params": dict(zip(("N", "Cab", "Car", "Cw", "Cm"), map(float, x))),
                "rms_1nm": band_rms(W1, pr, pt, m.reflectance, m.transmittance),
                "rms_5nm": band_rms(
                    W5, pr[i5], pt[i5], m.reflectance[i5], m.transmittance[i5]
                ),
                "seconds": ps,
            }
        }
        for name, free in (("default", None), ("structure", STRUCTURE[model])):
            f = invert(m.select(W5), model=model, free=free)
            entry[name] = {
                "values": dict(f.values),
                "uncertainty": dict(f.uncertainty),
                "derived": dict(f.derived),
                "rms_5nm": {
                    b: (v["reflectance"], v["transmittance"])
                    for b, v in f.rms_bands.items()
                },
                "seconds": f.seconds,
                "evaluations": f.evaluations,
            }
            print(
                label,
                name,
                entry[name]["rms_5nm"]["all"],
                round(f.seconds, 1),
                flush=True,
            )
        out[label] = entry
        print(label, "prospect", entry["prospect"]["rms_1nm"]["all"], flush=True)
    data["lopex"] = out
    hand = {"corn 0141/0142": "0.0202 / 0.0189"}
    report.append(
        "## LOPEX93 fits beside PROSPECT-D (goal: all-band RMS below PROSPECT-D's)\n"
    )
    report.append(
        "R and T jointly, adaxial, disk emitter at 8 degrees. phyllo fits the 421 "
        "points every 5 nm (the ABM data's grid) and its RMS is over them; "
        "PROSPECT-D is fitted to the 2101 1-nm points, its RMS given over those and "
        "over the same 421 points. `default`: chlorophyll, carotenoids, water, dry "
        "matter free; `structure`: the lobe exponents and the dry matter's three "
        "parts free as well.\n"
    )
    report.append(
        "| leaf | PROSPECT-D R / T (1 nm) | PROSPECT-D R / T (5-nm points) | phyllo default R / T | phyllo structure R / T | ABM hand-set (`phyllo validate`) |"
    )
    report.append("|---|---|---|---|---|---|")
    for label, e in out.items():
        p1 = e["prospect"]["rms_1nm"]["all"]
        p5 = e["prospect"]["rms_5nm"]["all"]
        d = e["default"]["rms_5nm"]["all"]
        s = e["structure"]["rms_5nm"]["all"]
        report.append(
            f"| {label} | {p1[0]:.4f} / {p1[1]:.4f} | {p5[0]:.4f} / {p5[1]:.4f} | "
            f"{d[0]:.4f} / {d[1]:.4f} | {s[0]:.4f} / {s[1]:.4f} | {hand.get(label, '')} |"
        )
    report.append("")
    report.append(
        "Per band (R / T), phyllo structure fit against PROSPECT-D at the 5-nm points:\n"
    )
    report.append(
        "| leaf | 400-700 phyllo | 400-700 PROSPECT-D | 700-1300 phyllo | 700-1300 PROSPECT-D | 1300-2500 phyllo | 1300-2500 PROSPECT-D |"
    )
    report.append("|---|---|---|---|---|---|---|")
    for label, e in out.items():
        cells = []
        for band in ("400-700", "700-1300", "1300-2500"):
            a = e["structure"]["rms_5nm"][band]
            b = e["prospect"]["rms_5nm"][band]
            cells += [f"{a[0]:.4f} / {a[1]:.4f}", f"{b[0]:.4f} / {b[1]:.4f}"]
        report.append(f"| {label} | " + " | ".join(cells) + " |")
    report.append("")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sections", default="speed,recovery,structure,lopex")
    ap.add_argument("--out", default="out/bench-invert.md")
    ap.add_argument("--json", default="out/bench-invert.json")
    args = ap.parse_args()
    report = [f"# phyllo invert: the goals measured\n\nMachine: {machine()}.\n"]
    data = {"machine": machine()}
    for section in args.sections.split(","):
        {
            "speed": speed,
            "recovery": recovery,
            "structure": unknown_structure,
            "lopex": lopex_fits,
        }[section](report, data)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text("\n".join(report) + "\n", encoding="utf-8")
    Path(args.json).write_text(json.dumps(data, indent=1), encoding="utf-8")
    print("\n".join(report))


if __name__ == "__main__":
    main()
