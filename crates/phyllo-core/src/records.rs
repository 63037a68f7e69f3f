//! The text forms of the instruments' results, written once for both front ends: the
//! JSON records of the goniophotometer and the interaction histograms, and their CSV
//! tables made from those records (so a result loaded back from JSON prints the same
//! CSV as the run that made it). Numbers are written in their shortest round-trip
//! form; the spectrophotometer's forms are [`crate::Spectrum::to_csv`] and
//! [`crate::Spectrum::to_json`].

use crate::error::{Error, Result};
use crate::goniophotometer::{Bdf, Goniophotometer};
use crate::interactions::Histogram;
use crate::models::Leaf;
use crate::spectrophotometer::Spectrophotometer;
use serde_json::{json, Value};

/// A row-major patch array as rows of the JSON (`[i][j]`).
fn rows(f: &[f64], phi: usize) -> Value {
    Value::Array(f.chunks(phi).map(|r| json!(r)).collect())
}

/// The `instrument` object of a goniophotometer result.
pub fn instrument_json(g: &Goniophotometer, rays: u64, seed: u64) -> Value {
    json!({
        "name": "goniophotometer",
        "source": g.source.name(),
        "incidence_deg": g.incidence_deg,
        "azimuth_deg": g.azimuth_deg,
        "patches": [g.patches.theta, g.patches.phi],
        "rays": rays,
        "seed": seed,
        "estimator": "analog",
    })
}

/// The JSON object of `phyllo gonio --format json`.
pub fn bdf_json(leaf: &Leaf, g: &Goniophotometer, rays: u64, seed: u64, bdfs: &[Bdf]) -> Value {
    let results: Vec<Value> = bdfs
        .iter()
        .map(|b| {
            let p = &b.patches;
            let omega: Vec<f64> = (0..p.per_hemisphere())
                .map(|i| p.projected_solid_angle_sr(i))
                .collect();
            json!({
                "incidence_deg": b.incidence_deg,
                "side": b.side.name(),
                "wavelength_nm": b.wavelength_nm,
                "theta_edges_deg": p.theta_edges_deg(),
                "phi_edges_deg": p.phi_edges_deg(),
                "projected_solid_angle_sr": omega,
                "brdf": rows(&b.brdf, p.phi),
                "brdf_se": rows(&b.brdf_se, p.phi),
                "btdf": rows(&b.btdf, p.phi),
                "btdf_se": rows(&b.btdf_se, p.phi),
                "reflectance": b.reflectance.value,
                "reflectance_se": b.reflectance.se,
                "transmittance": b.transmittance.value,
                "transmittance_se": b.transmittance.se,
                "absorptance": b.absorptance.value,
                "rays": b.rays,
                "events": b.events,
            })
        })
        .collect();
    json!({
        "leaf": leaf.to_json(),
        "instrument": instrument_json(g, rays, seed),
        "results": results,
    })
}

/// The JSON object of `phyllo interactions --format json`.
pub fn interactions_json(
    leaf: &Leaf,
    sp: &Spectrophotometer,
    rays: u64,
    seed: u64,
    max_events: u32,
    hist: &[Histogram],
) -> Value {
    let results: Vec<Value> = hist
        .iter()
        .map(|h| {
            let (m, r, t, a) = (
                h.mean(),
                h.reflectance(),
                h.transmittance(),
                h.absorptance(),
            );
            json!({
                "side": h.side.name(),
                "wavelength_nm": h.wavelength_nm,
                "rays": h.rays,
                "counts": h.counts,
                "overflow": h.overflow,
                "mean": m.value,
                "mean_se": m.se,
                "mode": h.mode(),
                "max_seen": h.max_seen,
                "reflected": r.value,
                "reflected_se": r.se,
                "transmitted": t.value,
                "transmitted_se": t.se,
                "absorbed": a.value,
                "absorbed_se": a.se,
            })
        })
        .collect();
    json!({
        "leaf": leaf.to_json(),
        "instrument": {
            "name": "spectrophotometer",
            "source": sp.source.name(),
            "incidence_deg": sp.incidence_deg,
            "rays": rays,
            "seed": seed,
            "estimator": "analog",
            "max_events": max_events,
        },
        "results": results,
    })
}

/// The CSV columns of the goniophotometer's table.
pub const BDF_CSV_HEADER: &str = "incidence_deg,side,wavelength_nm,hemisphere,theta_lo_deg,theta_hi_deg,phi_lo_deg,phi_hi_deg,bdf,bdf_se";

fn bad(what: &str) -> Error {
    Error::parse(format!("invalid result: {what}"))
}

/// A JSON number as the CSV writes it: an integer as such, any other number in its
/// shortest round-trip form, `null` as NaN.
fn num(v: &Value) -> Result<String> {
    match v {
        Value::Number(n) if n.is_u64() || n.is_i64() => Ok(n.to_string()),
        Value::Number(n) => Ok(format!("{}", n.as_f64().unwrap_or(f64::NAN))),
        Value::Null => Ok("NaN".into()),
        _ => Err(bad("a number expected")),
    }
}

fn field<'a>(v: &'a Value, key: &str) -> Result<&'a Value> {
    v.get(key)
        .ok_or_else(|| bad(&format!("missing key {key:?}")))
}

fn list<'a>(v: &'a Value, key: &str) -> Result<&'a Vec<Value>> {
    field(v, key)?
        .as_array()
        .ok_or_else(|| bad(&format!("{key:?} is not a list")))
}

/// The goniophotometer's CSV from its JSON record ([`bdf_json`]): one row per patch,
/// reflection hemisphere (BRDF) first.
pub fn bdf_csv(record: &Value) -> Result<String> {
    let mut out = String::from(BDF_CSV_HEADER);
    out.push('\n');
    for b in list(record, "results")? {
        let th = list(b, "theta_edges_deg")?;
        let ph = list(b, "phi_edges_deg")?;
        let side = field(b, "side")?.as_str().ok_or_else(|| bad("side"))?;
        let (inc, wl) = (
            num(field(b, "incidence_deg")?)?,
            num(field(b, "wavelength_nm")?)?,
        );
        for (hemisphere, f, se) in [
            ("reflection", "brdf", "brdf_se"),
            ("transmission", "btdf", "btdf_se"),
        ] {
            for (i, (row, row_se)) in list(b, f)?.iter().zip(list(b, se)?).enumerate() {
                let (row, row_se) = (
                    row.as_array().ok_or_else(|| bad(f))?,
                    row_se.as_array().ok_or_else(|| bad(se))?,
                );
                for (j, (v, e)) in row.iter().zip(row_se).enumerate() {
                    let edge = |e: &[Value], k: usize| {
                        e.get(k).ok_or_else(|| bad("patch edges")).and_then(num)
                    };
                    out.push_str(&format!(
                        "{inc},{side},{wl},{hemisphere},{},{},{},{},{},{}\n",
                        edge(th, i)?,
                        edge(th, i + 1)?,
                        edge(ph, j)?,
                        edge(ph, j + 1)?,
                        num(v)?,
                        num(e)?
                    ));
                }
            }
        }
    }
    Ok(out)
}

/// The interaction histograms' CSV from their JSON record ([`interactions_json`]): one
/// row per side and wavelength, the summary columns then the rays with 0, 1, ...,
/// max_events visits (`n_0` ...) and above.
pub fn interactions_csv(record: &Value) -> Result<String> {
    let results = list(record, "results")?;
    let max = match results.first() {
        Some(h) => list(h, "counts")?.len().saturating_sub(1),
        None => 0,
    };
    let mut out = String::from(
        "side,wavelength_nm,rays,mean,mean_se,mode,max_seen,reflected,reflected_se,transmitted,transmitted_se,absorbed,absorbed_se",
    );
    for n in 0..=max {
        out.push_str(&format!(",n_{n}"));
    }
    out.push_str(&format!(",n_over_{max}\n"));
    for h in results {
        out.push_str(field(h, "side")?.as_str().ok_or_else(|| bad("side"))?);
        for key in [
            "wavelength_nm",
            "rays",
            "mean",
            "mean_se",
            "mode",
            "max_seen",
            "reflected",
            "reflected_se",
            "transmitted",
            "transmitted_se",
            "absorbed",
            "absorbed_se",
        ] {
            out.push(',');
            out.push_str(&num(field(h, key)?)?);
        }
        for c in list(h, "counts")? {
            out.push(',');
            out.push_str(&num(c)?);
        }
        out.push(',');
        out.push_str(&num(field(h, "overflow")?)?);
        out.push('\n');
    }
    Ok(out)
}
