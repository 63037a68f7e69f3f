//! Named leaves, each with its source.

use crate::error::{Error, Result};
use crate::models::abm2006::Abm2006;
use crate::models::abm97::Abm97;
use crate::models::dorsiventral::Dorsiventral;
use crate::models::Leaf;

/// One preset: its name, model and where its numbers come from.
#[derive(Debug, Clone)]
pub struct Preset {
    /// Name used by `--preset`.
    pub name: &'static str,
    /// Model name.
    pub model: &'static str,
    /// Where the parameters come from.
    pub source: &'static str,
}

/// Every preset phyllo ships.
pub const PRESETS: &[Preset] = &[
    Preset {
        name: "soybean-1997",
        model: "abm97",
        source: "Baranoski & Rokne 1997, Table 1 (soybean)",
    },
    Preset {
        name: "soybean-1997-reduced",
        model: "abm97-reduced",
        source: "Baranoski & Rokne 1997, Table 1 (soybean), reduced to states 1 and 2 (section 5)",
    },
    Preset {
        name: "corn-0141",
        model: "abmu",
        source: "ABM-U/ABM-B reference program (NPSG), samples/lopex_0141_0142.json: maize, LOPEX93 0141/0142, run as ABM-U (palisade ratio ignored)",
    },
    Preset {
        name: "soybean-0219",
        model: "abmb",
        source: "ABM-U/ABM-B reference program (NPSG), samples/lopex_0219_0220.json: soybean, LOPEX93 0219/0220, run as ABM-B",
    },
    Preset {
        name: "soybean-0219-dorsiventral",
        model: "dorsiventral",
        source: "phyllo's dorsiventral extension of soybean-0219: the same leaf with 70% of its pigments, water and dry matter in the palisade and 30% in the spongy tissue (spec 2.3)",
    },
];

/// The names of every preset, comma-separated (for messages).
pub fn names() -> String {
    PRESETS
        .iter()
        .map(|p| p.name)
        .collect::<Vec<_>>()
        .join(", ")
}

/// The leaf of a preset.
pub fn preset(name: &str) -> Result<Leaf> {
    match name {
        "soybean-1997" => Ok(Leaf::Abm97(Abm97::soybean_1997())),
        "soybean-1997-reduced" => {
            let mut p = Abm97::soybean_1997();
            p.eta_a = None;
            Ok(Leaf::Abm97Reduced(p))
        }
        "corn-0141" => Ok(Leaf::Abmu(Abm2006::corn_0141())),
        "soybean-0219" => Ok(Leaf::Abmb(Abm2006::soybean_0219())),
        "soybean-0219-dorsiventral" => Ok(Leaf::Dorsiventral(Dorsiventral::soybean_0219())),
        _ => Err(Error::UnknownPreset {
            name: crate::error::quoted(name),
            allowed: names(),
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_listed_preset_builds() {
        for p in PRESETS {
            let leaf = preset(p.name).unwrap();
            assert_eq!(leaf.model(), p.model);
            leaf.stack(550.0).unwrap();
        }
        assert!(matches!(preset("oak"), Err(Error::UnknownPreset { .. })));
    }
}
