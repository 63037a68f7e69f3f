//! The exact solver's files import one another one way only: every reference from one
//! file of `src/exact/` to another (`use super::x`, a path `super::x::f`,
//! `crate::exact::x`, in any nested module, tests included) forms a graph without
//! cycles, with `mod.rs` (the solver's entry points) importing the others and imported
//! by none. The graph is printed in dependency order (`--nocapture`).

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// The code of `text` without comments (`//` to the end of the line; the solver has
/// no `//` inside string literals).
fn code(text: &str) -> String {
    text.lines()
        .map(|l| l.find("//").map_or(l, |i| &l[..i]))
        .collect::<Vec<_>>()
        .join("\n")
}

/// The first path segment of each item of a `use` tree starting at `s` (a name, or a
/// brace group of items).
fn heads(s: &str) -> Vec<String> {
    let s = s.trim_start();
    if let Some(rest) = s.strip_prefix('{') {
        let mut depth = 0;
        let mut items = Vec::new();
        let mut cur = String::new();
        for ch in rest.chars() {
            match ch {
                '{' => depth += 1,
                '}' if depth == 0 => break,
                '}' => depth -= 1,
                ',' if depth == 0 => {
                    items.push(std::mem::take(&mut cur));
                    continue;
                }
                _ => {}
            }
            cur.push(ch);
        }
        items.push(cur);
        items
            .iter()
            .filter_map(|i| {
                let name: String = i
                    .trim()
                    .chars()
                    .take_while(|c| c.is_alphanumeric() || *c == '_')
                    .collect();
                (!name.is_empty()).then_some(name)
            })
            .collect()
    } else {
        let name: String = s
            .chars()
            .take_while(|c| c.is_alphanumeric() || *c == '_')
            .collect();
        vec![name]
    }
}

/// The modules of `exact` that file `name` (a module of `exact`, or `mod` for mod.rs)
/// refers to; `mod` where it names an item of mod.rs.
fn references(name: &str, text: &str, modules: &BTreeSet<String>) -> BTreeSet<String> {
    let text = code(text);
    let target = |seg: &str| -> String {
        if modules.contains(seg) {
            seg.to_string()
        } else {
            "mod".to_string()
        }
    };
    let mut out = BTreeSet::new();
    // Depth of nested `mod x {` blocks at each byte, by brace counting.
    let bytes = text.as_bytes();
    let mut depth_at = vec![0usize; bytes.len() + 1];
    let mut braces = 0usize;
    let mut mod_starts: Vec<usize> = Vec::new(); // brace depth at which a mod opened
    let mut i = 0;
    while i < bytes.len() {
        if text[i..].starts_with("mod ") && (i == 0 || !bytes[i - 1].is_ascii_alphanumeric()) {
            // `mod x {` opens a nested module (`mod x;` declares a file).
            let rest = &text[i..];
            if let Some(j) = rest.find(['{', ';']) {
                if rest.as_bytes()[j] == b'{' {
                    mod_starts.push(braces);
                }
            }
        }
        match bytes[i] {
            b'{' => braces += 1,
            b'}' => {
                braces -= 1;
                if mod_starts.last() == Some(&braces) {
                    mod_starts.pop();
                }
            }
            _ => {}
        }
        depth_at[i + 1] = mod_starts.len();
        i += 1;
    }
    let mut at = 0;
    while let Some(k) = text[at..].find("super::") {
        let start = at + k;
        if start > 0 && (bytes[start - 1].is_ascii_alphanumeric() || bytes[start - 1] == b'_') {
            at = start + 7;
            continue;
        }
        let mut ups = 0;
        let mut p = start;
        while text[p..].starts_with("super::") {
            ups += 1;
            p += 7;
        }
        let depth = depth_at[start];
        if name != "mod" && ups > depth {
            // Out of this file into `exact`: the next segment is a sibling or an
            // item of mod.rs.
            if ups == depth + 1 {
                for h in heads(&text[p..]) {
                    if h != "*" && !h.is_empty() {
                        out.insert(target(&h));
                    }
                }
            }
        }
        at = p;
    }
    let mut at = 0;
    while let Some(k) = text[at..].find("crate::exact") {
        let p = at + k + "crate::exact".len();
        if let Some(rest) = text[p..].strip_prefix("::") {
            for h in heads(rest) {
                out.insert(target(&h));
            }
        } else {
            out.insert("mod".to_string());
        }
        at = p;
    }
    // mod.rs refers to its children by their bare names.
    if name == "mod" {
        for m in modules {
            for pat in [format!("use {m}::"), format!("{m}::")] {
                if text.contains(&pat) {
                    out.insert(m.clone());
                }
            }
        }
    }
    out.remove(name);
    out
}

#[test]
fn exact_modules_import_one_way() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("src/exact");
    let mut files: BTreeMap<String, String> = BTreeMap::new();
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().and_then(|e| e.to_str()) == Some("rs") {
            let name = path.file_stem().unwrap().to_str().unwrap().to_string();
            files.insert(name, std::fs::read_to_string(&path).unwrap());
        }
    }
    let modules: BTreeSet<String> = files.keys().filter(|n| *n != "mod").cloned().collect();
    let graph: BTreeMap<String, BTreeSet<String>> = files
        .iter()
        .map(|(n, t)| (n.clone(), references(n, t, &modules)))
        .collect();
    // Every module is reached from mod.rs's declarations.
    for m in &modules {
        assert!(
            files["mod"].contains(&format!("mod {m};")),
            "src/exact/{m}.rs is not declared in mod.rs"
        );
    }
    for (n, refs) in &graph {
        assert!(
            n == "mod" || !refs.contains("mod"),
            "{n} imports from mod.rs"
        );
    }
    // Kahn's algorithm: a topological order exists exactly when there is no cycle.
    let mut order: Vec<String> = Vec::new();
    let mut left: BTreeMap<String, BTreeSet<String>> = graph.clone();
    while !left.is_empty() {
        let ready: Vec<String> = left
            .iter()
            .filter(|(_, refs)| refs.iter().all(|r| !left.contains_key(r)))
            .map(|(n, _)| n.clone())
            .collect();
        assert!(
            !ready.is_empty(),
            "import cycle among {:?}",
            left.iter()
                .map(|(n, r)| format!("{n} -> {r:?}"))
                .collect::<Vec<_>>()
        );
        for n in ready {
            left.remove(&n);
            order.push(n);
        }
    }
    for n in &order {
        println!("{n} -> {:?}", graph[n]);
    }
}
