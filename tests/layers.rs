//! The layer order of ARCHITECTURE.md, held: every `crate::X` path (a `use`, a path in
//! code, a doc link) and every `super::` chain that climbs to the crate root in
//! `src/<folder>/**/*.rs` must name a folder of a lower layer (or its own folder).
//! `model` and `units` are the crate `crates/model` and the batch kernels `crates/kernels`:
//! Cargo holds what those import (neither depends on this crate); inside the model crate,
//! `units` may import nothing of the model, checked here too.

use std::path::{Path, PathBuf};

/// The layers, bottom first; a folder may import the folders of lower layers only.
/// Keep in step with ARCHITECTURE.md ("Layers").
const LAYERS: &[&[&str]] = &[
    &["units"],
    &["model", "can", "report"],
    &["controller"],
    &["hil", "offline"],
    &["config"],
    &["scenario", "fmu"],
];

/// Layers that live in crates of their own (`crate::` there means that crate).
const IN_CRATES: &[&str] = &["units", "model"];

/// Items at the crate root that belong to a folder (`#[macro_export]` puts macros there).
const ROOT_ITEMS: &[(&str, &str)] = &[("dispatch_modes", "model")];

fn rank(folder: &str) -> Option<usize> {
    LAYERS.iter().position(|l| l.contains(&folder))
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

fn ident_at(s: &str) -> &str {
    let end = s
        .find(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
        .unwrap_or(s.len());
    &s[..end]
}

/// The top-level names `text` reaches through `crate::` (also `crate::{a, b::c}`), with
/// their line numbers.
fn crate_paths(text: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let mut rest = line;
        while let Some(i) = rest.find("crate::") {
            // `$crate::` in a macro is the same path.
            let before = rest[..i].chars().last();
            rest = &rest[i + "crate::".len()..];
            if before.is_some_and(|c| c.is_ascii_alphanumeric() || c == '_') {
                continue;
            }
            if let Some(group) = rest.strip_prefix('{') {
                // Top-level names of the group: depth-0 items before `::`, `,` or `}`.
                let (mut depth, mut at_item) = (0, true);
                for (j, c) in group.char_indices() {
                    match c {
                        '{' => depth += 1,
                        '}' if depth == 0 => break,
                        '}' => depth -= 1,
                        ',' if depth == 0 => at_item = true,
                        c if at_item && depth == 0 && c.is_ascii_alphabetic() => {
                            out.push((n + 1, ident_at(&group[j..]).to_string()));
                            at_item = false;
                        }
                        _ => {}
                    }
                }
            } else {
                out.push((n + 1, ident_at(rest).to_string()));
            }
        }
    }
    out
}

/// The top-level names `text` reaches by a `super::` chain that climbs out of the folder
/// (`depth`: how far the file's module is below the crate root; an inline `mod x {`, as
/// rustfmt lays it out, adds one until its `}` at the same indent).
fn super_paths(text: &str, depth: usize) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    let mut inline: Vec<usize> = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let indent = line.len() - line.trim_start().len();
        let t = line.trim();
        if inline.last() == Some(&indent) && t == "}" {
            inline.pop();
        }
        let words: Vec<&str> = t.split_whitespace().collect();
        if t.ends_with('{') && words.iter().rev().nth(2) == Some(&"mod") {
            inline.push(indent);
        }
        let depth = depth + inline.len();
        let mut rest = line;
        while let Some(i) = rest.find("super::") {
            let before = rest[..i].chars().last();
            rest = &rest[i..];
            if before.is_some_and(|c| c.is_ascii_alphanumeric() || c == '_' || c == ':') {
                rest = &rest["super::".len()..];
                continue;
            }
            let mut k = 0;
            while let Some(r) = rest.strip_prefix("super::") {
                rest = r;
                k += 1;
            }
            if k >= depth {
                out.push((n + 1, ident_at(rest).to_string()));
            }
        }
    }
    out
}

/// How far the module of `rel` (a path below a crate's `src/`) is below the crate root:
/// `hil/live/mod.rs` is `hil::live` (2), `hil/plant.rs` is `hil::plant` (2).
fn module_depth(rel: &Path) -> usize {
    let parts = rel.components().count();
    if rel.ends_with("mod.rs") {
        parts - 1
    } else {
        parts
    }
}

/// Every import that points sideways or up: `file:line: folder → target`.
fn violations(src: &Path) -> Vec<String> {
    let mut bad = Vec::new();
    for layer in LAYERS {
        for folder in layer.iter().filter(|f| !IN_CRATES.contains(f)) {
            let here = rank(folder).unwrap();
            let base = src.join(folder);
            let mut files = Vec::new();
            if base.is_dir() {
                rust_files(&base, &mut files);
            } else {
                files.push(src.join(format!("{folder}.rs")));
            }
            for f in files {
                let text = std::fs::read_to_string(&f).unwrap();
                let rel = f.strip_prefix(src).unwrap();
                let depth = module_depth(rel);
                let found = crate_paths(&text)
                    .into_iter()
                    .chain(super_paths(&text, depth));
                for (line, name) in found {
                    let target = ROOT_ITEMS
                        .iter()
                        .find(|(item, _)| *item == name)
                        .map_or(name.as_str(), |(_, owner)| owner);
                    if target == *folder {
                        continue;
                    }
                    let ok = rank(target).is_some_and(|r| r < here);
                    if !ok {
                        bad.push(format!("{}:{line}: {folder} → {target}", rel.display()));
                    }
                }
            }
        }
    }
    bad
}

#[test]
fn imports_point_down_the_layers() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    // Every folder of the library is in a layer (a new one must be placed).
    let lib = std::fs::read_to_string(src.join("lib.rs")).unwrap();
    for line in lib.lines() {
        if let Some(m) = line.strip_prefix("pub mod ") {
            let m = m.trim_end_matches(';');
            assert!(
                rank(m).is_some(),
                "src/{m} is in no layer of tests/layers.rs"
            );
        }
    }
    let bad = violations(&src);
    assert!(
        bad.is_empty(),
        "imports against the layer order (ARCHITECTURE.md):\n{}",
        bad.join("\n")
    );
}

#[test]
fn units_imports_nothing_of_the_model() {
    // In crates/model, `units` is a module below the crate root, which is the model.
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("crates/model/src");
    assert!(
        src.join("lib.rs").is_file(),
        "the model crate moved: update tests/layers.rs"
    );
    let mut files = Vec::new();
    rust_files(&src.join("units"), &mut files);
    assert!(!files.is_empty());
    let mut bad = Vec::new();
    for f in files {
        let text = std::fs::read_to_string(&f).unwrap();
        let rel = f.strip_prefix(&src).unwrap();
        let depth = module_depth(rel);
        for (line, name) in crate_paths(&text)
            .into_iter()
            .chain(super_paths(&text, depth))
        {
            if name != "units" {
                bad.push(format!("{}:{line}: units → {name}", rel.display()));
            }
        }
    }
    assert!(
        bad.is_empty(),
        "units imports the model:\n{}",
        bad.join("\n")
    );
}

#[test]
fn the_scanner_sees_every_spelling() {
    let text = "use crate::hil::plant;\nuse crate::{config::Config, can};\n\
                let x = $crate::model::MAX_MODES;\nfn f() { crate::units::parse(); }\n\
                let y = mycrate::no;";
    let names: Vec<String> = crate_paths(text).into_iter().map(|(_, n)| n).collect();
    assert_eq!(names, ["hil", "config", "can", "model", "units"]);
    let text = "use super::plant;\nuse super::super::can::Frame;\n";
    let up: Vec<String> = super_paths(text, 2).into_iter().map(|(_, n)| n).collect();
    assert_eq!(up, ["can"]);
    assert!(super_paths(text, 3).is_empty());
    let text = "mod tests {\n    use super::*;\n    use super::super::model;\n}\nuse super::can;\n";
    let up: Vec<String> = super_paths(text, 1).into_iter().map(|(_, n)| n).collect();
    assert_eq!(up, ["model", "can"]);
}
