//! A byte fuzzer for the leaf-file and sample-JSON parsers: random bytes, valid files
//! with random byte edits, and valid keys with random values. Whatever the input,
//! parsing returns a valid leaf (whose stacks build) or an error of one line, never a
//! panic. Seeded and bounded here (2,000 inputs per parser); a longer run on demand:
//! `PHYLLO_FUZZ_CASES=1000000 cargo test --release -p phyllo-core --test suite fuzz_parsers`.

use phyllo_core::Leaf;
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed, TestRunner};

const TOML_LEAVES: [&str; 3] = [
    "model = \"abm97\"\neta_c = 1.6\nob = 5.0\neta_m = 1.41\nchlorophyll_ug_cm2 = 43.62\nmesophyll_thickness_cm = 0.0072\neta_a = 1.42\n",
    "model = \"abmb\"\nthickness_m = 1.66e-4\nmesophyll_fraction = 0.5\nchlorophyll_a_g_cm3 = 0.0039775\nchlorophyll_b_g_cm3 = 0.0011613\ncarotenoids_g_cm3 = 0.0011323\nprotein_g_cm3 = 0.0787059\ncellulose_g_cm3 = 0.0377565\nlignin_g_cm3 = 0.0107441\ncuticle_undulations = 5.0\nepidermis_cell_caps = 5.0\npalisade_cell_caps = 1.0\nspongy_cell_caps = 5.0\n",
    "model = \"abm97-reduced\"\neta_c = 1.6\nob = 5.0\neta_m = 1.41\nchlorophyll_ug_cm2 = 43.62\nmesophyll_thickness_cm = 0.0072\ncarotenoids_ug_cm2 = 8\nchlorophyll_sac = \"prospect\"\n",
];

fn sample_json() -> String {
    std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/data/npsg/samples/lopex_0219_0220.json"
    ))
    .unwrap()
}

/// Random bytes, or a valid text with random byte edits.
fn inputs(valid: Vec<String>) -> impl Strategy<Value = Vec<u8>> {
    let edited = (
        prop::sample::select(valid),
        prop::collection::vec((any::<prop::sample::Index>(), any::<u8>(), 0..3u8), 1..8),
    )
        .prop_map(|(text, edits)| {
            let mut b = text.into_bytes();
            for (at, byte, kind) in edits {
                let i = at.index(b.len() + 1);
                match kind {
                    0 => b.insert(i, byte),
                    1 if i < b.len() => {
                        b.remove(i);
                    }
                    _ if i < b.len() => b[i] = byte,
                    _ => b.push(byte),
                }
            }
            b
        });
    let values = prop_oneof![
        Just("1e308".to_string()),
        Just("-1e308".to_string()),
        Just("5e-324".to_string()),
        Just("nan".to_string()),
        Just("inf".to_string()),
        Just("-0.0".to_string()),
        Just("18446744073709551616".to_string()),
        Just("\"text\"".to_string()),
        Just("true".to_string()),
        Just("[1, 2]".to_string()),
        Just("{ a = 1 }".to_string()),
        any::<f64>().prop_map(|x| format!("{x:e}")),
        any::<i64>().prop_map(|x| x.to_string()),
    ];
    let keyed = (
        prop::sample::select(TOML_LEAVES.to_vec()),
        prop::collection::vec((0..20usize, values), 1..4),
    )
        .prop_map(|(text, repl)| {
            let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
            for (k, v) in repl {
                let k = k % lines.len();
                let key = lines[k].split('=').next().unwrap_or("").trim().to_string();
                lines[k] = format!("{key} = {v}");
            }
            (lines.join("\n") + "\n").into_bytes()
        });
    prop_oneof![
        2 => prop::collection::vec(any::<u8>(), 0..512),
        4 => edited,
        4 => keyed,
    ]
}

fn cases() -> u32 {
    std::env::var("PHYLLO_FUZZ_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(2000)
}

/// Parse `bytes` as `source` with `model`: a leaf whose stacks build, or one line.
fn parses_or_refuses(bytes: &[u8], source: &str, model: Option<&str>) -> Result<(), TestCaseError> {
    match Leaf::read(bytes, source, model) {
        Ok(leaf) => {
            leaf.validate()
                .map_err(|e| TestCaseError::fail(format!("parsed but invalid: {e}")))?;
            let (lo, hi) = leaf.wavelength_range_nm();
            for w in [lo, 0.5 * (lo + hi), hi] {
                let s = leaf.stack(w);
                prop_assert!(s.is_ok(), "a parsed leaf's stack at {w} nm: {:?}", s.err());
            }
        }
        Err(e) => {
            let m = e.to_string();
            prop_assert!(!m.contains('\n') && !m.is_empty(), "{m:?}");
            prop_assert!(m.len() < 600, "{} characters: {m}", m.len());
        }
    }
    Ok(())
}

fn runner() -> TestRunner {
    TestRunner::new(Config {
        cases: cases(),
        rng_seed: RngSeed::Fixed(17),
        failure_persistence: None,
        ..Config::default()
    })
}

#[test]
fn leaf_files_parse_or_are_refused_with_one_line() {
    let valid: Vec<String> = TOML_LEAVES.iter().map(|s| s.to_string()).collect();
    runner()
        .run(&inputs(valid), |b| parses_or_refuses(&b, "fuzz.toml", None))
        .unwrap();
}

#[test]
fn sample_json_files_parse_or_are_refused_with_one_line() {
    runner()
        .run(&inputs(vec![sample_json()]), |b| {
            parses_or_refuses(&b, "fuzz.json", Some("abmb"))?;
            parses_or_refuses(&b, "fuzz.json", Some("abmu"))
        })
        .unwrap();
}
