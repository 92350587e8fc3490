//! The crate's layers (`../shared/DESIGN.md` §2) as a test: every reference one top-level
//! module of `src/` makes to another — `use crate::…`, a `crate::…` path in code, a doc link
//! `[crate::…]`, a `super::super::…` that climbs out of its top-level module — must be
//! allowed by [`ALLOWED`], and the allowed graph has no cycle. A failure names the file, the
//! line and the path, e.g. `src/xr/tracked.rs:13: xr may not import app (crate::app::calibrate)`.
//!
//! The checker is a small lexer, not a Rust parser: it blanks string and character literals
//! and ordinary comments (so prose and messages never count), keeps doc comments (a doc link
//! is a dependency of the documentation, and a broken layer there reads as a real one), and
//! tracks inline `mod name { … }` blocks so `super` is resolved from the right depth.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Which top-level modules each top-level module may name. Bottom to top; one line of why
/// per row. A module may always name itself.
const ALLOWED: &[(&str, &[&str], &str)] = &[
    (
        "math",
        &[],
        "SE(3) poses and small helpers: the bottom of everything",
    ),
    (
        "clock",
        &[],
        "thread CPU clock: a leaf every timing layer reads",
    ),
    (
        "types",
        &["math"],
        "shared plain data (input, shape, outputs, tick record, faults)",
    ),
    (
        "record",
        &["types"],
        "old path of types::record, kept as a re-export",
    ),
    (
        "colocate",
        &["math"],
        "device ↔ tracked-space calibration maths (Kabsch fit, pairs)",
    ),
    (
        "geom",
        &["math"],
        "meshes, BVH, exact queries: pure geometry",
    ),
    (
        "grasp",
        &["math", "geom", "types"],
        "the paper's §4–5, pure: queries geometry, emits types",
    ),
    (
        "sim",
        &["math", "geom", "types"],
        "rapier world + scene assets: meshes from geom, θ types",
    ),
    (
        "hand",
        &["math", "geom", "types", "grasp"],
        "rigs and IK; fitting uses eq 5–7's tips",
    ),
    (
        "device",
        &["math", "types"],
        "haptic devices read u and take f_u: shared types only",
    ),
    (
        "rt",
        &["math", "types", "grasp", "sim", "device", "clock"],
        "the kHz tick composes these",
    ),
    (
        "take",
        &["math", "types", "geom", "grasp", "sim", "hand"],
        "takes, export, retargeting",
    ),
    (
        "audio",
        &["math", "types"],
        "contact sounds from tick records only (snapshot types)",
    ),
    (
        "gpu",
        &[],
        "every ash call behind a safe API: knows nothing of the app",
    ),
    (
        "render",
        &["gpu", "hand", "geom", "math", "types", "clock"],
        "draws snapshots (records, rigs, meshes); never sim, rt, bench or app",
    ),
    (
        "xr",
        &["gpu", "render", "math", "types", "colocate", "clock"],
        "OpenXR pieces: swapchains, input, views, the tracked calibration source; never app",
    ),
    (
        "ui",
        &["math", "types", "grasp", "device"],
        "the panel edits θ and GPR settings (grasp) and maps the mouse (device)",
    ),
    (
        "study",
        &[
            "math", "types", "geom", "grasp", "sim", "hand", "device", "rt", "take",
        ],
        "tasks as protocols: plans the operator's script (device, rt's safety limits), scores takes",
    ),
    (
        "bench",
        &[
            "math", "clock", "types", "colocate", "geom", "grasp", "sim", "hand", "device", "rt",
            "take", "audio", "gpu", "render", "xr", "ui",
        ],
        "measures every layer below the app",
    ),
    (
        "app",
        &[
            "math", "clock", "types", "colocate", "geom", "grasp", "sim", "hand", "device", "rt",
            "take", "audio", "gpu", "render", "xr", "ui", "study", "bench",
        ],
        "composition root: wires everything",
    ),
];

/// Modules every layer may use (leaves that are not a layer's choice).
const EVERYONE: &[&str] = &["clock"];

/// Old paths kept as re-exports: a reference to the first counts as one to the second.
const ALIASES: &[(&str, &str)] = &[("record", "types")];

/// One cross-module reference found in a file.
#[derive(Clone, Debug, PartialEq, Eq)]
struct Reference {
    line: usize,
    /// Top-level module named.
    target: String,
    /// The path as written, up to the first non-path character.
    path: String,
}

/// A file's text with literals and comments blanked, newlines kept, so offsets map to lines.
/// `keep_docs`: doc comments (`///`, `//!`, `/** */`, `/*! */`) are kept as text.
fn blank(src: &str, keep_docs: bool) -> String {
    let b = src.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    let blank_to = |out: &mut Vec<u8>, s: &[u8]| {
        out.extend(s.iter().map(|&c| if c == b'\n' { b'\n' } else { b' ' }))
    };
    while i < b.len() {
        let c = b[i];
        let next = b.get(i + 1).copied();
        if c == b'/' && next == Some(b'/') {
            let end = b[i..]
                .iter()
                .position(|&c| c == b'\n')
                .map_or(b.len(), |p| i + p);
            let doc =
                matches!(b.get(i + 2), Some(b'/') | Some(b'!')) && b.get(i + 3) != Some(&b'/');
            if doc && keep_docs {
                out.extend(b"   ");
                out.extend(&b[i + 3..end]);
            } else {
                blank_to(&mut out, &b[i..end]);
            }
            i = end;
        } else if c == b'/' && next == Some(b'*') {
            let doc =
                matches!(b.get(i + 2), Some(b'*') | Some(b'!')) && !b[i..].starts_with(b"/**/");
            let (mut depth, mut j) = (1, i + 2);
            while j < b.len() && depth > 0 {
                if b[j] == b'/' && b.get(j + 1) == Some(&b'*') {
                    depth += 1;
                    j += 2;
                } else if b[j] == b'*' && b.get(j + 1) == Some(&b'/') {
                    depth -= 1;
                    j += 2;
                } else {
                    j += 1;
                }
            }
            if doc && keep_docs {
                out.extend(b"   ");
                out.extend(&b[i + 3..j.saturating_sub(2).max(i + 3)]);
                out.extend(b"  ");
            } else {
                blank_to(&mut out, &b[i..j]);
            }
            i = j;
        } else if c == b'"' || (matches!(c, b'r' | b'b') && starts_raw_or_byte_string(&b[i..])) {
            let start = i;
            // Prefix: b, r, br, then hashes.
            while b[i] != b'"' && b[i] != b'#' {
                i += 1;
            }
            let hashes = b[i..].iter().take_while(|&&c| c == b'#').count();
            i += hashes;
            let raw = b[start..i].contains(&b'r');
            i += 1; // opening quote
            while i < b.len() {
                if !raw && b[i] == b'\\' {
                    i += 2;
                    continue;
                }
                if b[i] == b'"'
                    && b[i + 1..]
                        .iter()
                        .take(hashes)
                        .filter(|&&c| c == b'#')
                        .count()
                        == hashes
                {
                    i += 1 + hashes;
                    break;
                }
                i += 1;
            }
            let i_end = i.min(b.len());
            blank_to(&mut out, &b[start..i_end]);
            i = i_end;
        } else if c == b'\'' {
            // A char literal ('x', '\n', '\u{..}') or a lifetime ('a): only the former is blanked.
            let end = if next == Some(b'\\') {
                b.get(i + 3..)
                    .and_then(|t| t.iter().position(|&c| c == b'\''))
                    .map(|p| i + 4 + p)
            } else {
                let ch = std::str::from_utf8(&b[i + 1..])
                    .ok()
                    .and_then(|s| s.chars().next());
                ch.and_then(|ch| {
                    let after = i + 1 + ch.len_utf8();
                    (b.get(after) == Some(&b'\'')).then_some(after + 1)
                })
            };
            match end {
                Some(e) => {
                    blank_to(&mut out, &b[i..e]);
                    i = e;
                }
                None => {
                    out.push(c);
                    i += 1;
                }
            }
        } else {
            out.push(c);
            i += 1;
        }
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// `r"`, `r#"`, `b"`, `br"`, `br#"` at the start of `s`, not inside an identifier (the
/// caller checks the previous character).
fn starts_raw_or_byte_string(s: &[u8]) -> bool {
    let mut k = 0;
    if s.first() == Some(&b'b') {
        k = 1;
    }
    if s.get(k) == Some(&b'r') {
        k += 1;
        while s.get(k) == Some(&b'#') {
            k += 1;
        }
    }
    k > 0 && s.get(k) == Some(&b'"')
}

fn is_ident(c: u8) -> bool {
    c.is_ascii_alphanumeric() || c == b'_'
}

fn line_of(text: &str, offset: usize) -> usize {
    text.as_bytes()[..offset]
        .iter()
        .filter(|&&c| c == b'\n')
        .count()
        + 1
}

/// The identifiers that start each item of a `{a::b, c, d::{e}}` group at `s[0] == '{'`.
fn group_heads(s: &[u8]) -> Vec<(String, String)> {
    let mut heads = Vec::new();
    let (mut depth, mut i, mut item_start) = (0, 0, true);
    while i < s.len() {
        match s[i] {
            b'{' => {
                depth += 1;
                if depth == 1 {
                    item_start = true;
                }
                i += 1;
            }
            b'}' => {
                depth -= 1;
                i += 1;
                if depth == 0 {
                    break;
                }
            }
            b',' if depth == 1 => {
                item_start = true;
                i += 1;
            }
            c if depth == 1 && item_start && is_ident(c) => {
                let end = i + s[i..].iter().take_while(|&&c| is_ident(c)).count();
                let path_end = end
                    + s[end..]
                        .iter()
                        .take_while(|&&c| is_ident(c) || c == b':')
                        .count();
                let head = String::from_utf8_lossy(&s[i..end]).into_owned();
                let path = String::from_utf8_lossy(&s[i..path_end])
                    .trim_end_matches(':')
                    .to_owned();
                heads.push((head, path));
                item_start = false;
                i = path_end;
            }
            _ => i += 1,
        }
    }
    heads
}

/// Reads a `crate::`-rooted path at `s` (just after `crate::`): the top-level module(s) it
/// names and the text as written.
fn heads_after_root(s: &[u8], root: &str) -> Vec<(String, String)> {
    let s_trim = s.iter().take_while(|c| c.is_ascii_whitespace()).count();
    let s = &s[s_trim..];
    if s.first() == Some(&b'{') {
        return group_heads(s)
            .into_iter()
            .filter(|(h, _)| h != "self")
            .map(|(h, p)| (h, format!("{root}::{p}")))
            .collect();
    }
    let end = s.iter().take_while(|&&c| is_ident(c)).count();
    if end == 0 {
        return Vec::new();
    }
    let path_end = end
        + s[end..]
            .iter()
            .take_while(|&&c| is_ident(c) || c == b':')
            .count();
    let head = String::from_utf8_lossy(&s[..end]).into_owned();
    let path = String::from_utf8_lossy(&s[..path_end])
        .trim_end_matches(':')
        .to_owned();
    vec![(head, format!("{root}::{path}"))]
}

/// Module depth at each byte offset of `code` (docs and literals blanked): the file's own
/// depth plus the inline `mod name {` blocks open there.
fn inline_mod_depths(code: &str, base: usize) -> Vec<usize> {
    let b = code.as_bytes();
    let mut depths = vec![base; b.len() + 1];
    // Stack of brace depths at which an inline module opened.
    let mut mods: Vec<usize> = Vec::new();
    let mut braces = 0usize;
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'{' {
            braces += 1;
            // Was this brace preceded by `mod IDENT`?
            let before = code[..i].trim_end();
            let ident_len = before.bytes().rev().take_while(|&c| is_ident(c)).count();
            let head = before[..before.len() - ident_len].trim_end();
            if ident_len > 0
                && head.ends_with("mod")
                && !head[..head.len() - 3].bytes().last().is_some_and(is_ident)
            {
                mods.push(braces);
            }
        } else if b[i] == b'}' {
            if mods.last() == Some(&braces) {
                mods.pop();
            }
            braces = braces.saturating_sub(1);
        }
        depths[i] = base + mods.len();
        i += 1;
    }
    depths
}

/// Whether a path in a doc comment that starts right after `before` is a link target:
/// ``[`crate::x`]``, `[text](crate::x)`, `[text][crate::x]` or `[text]: crate::x`. A path
/// merely mentioned in backticks is prose about another module, not a dependency.
fn is_doc_link(before: &str) -> bool {
    let b = before.trim_end_matches('`');
    b.ends_with('[') || b.ends_with("](") || b.trim_end().ends_with("]:")
}

/// Every reference in one file that leaves its top-level module. `module_path` is the
/// file's module path (`["xr", "tracked"]` for `src/xr/tracked.rs`).
fn references(src: &str, module_path: &[&str]) -> Vec<Reference> {
    let own = module_path[0];
    let with_docs = blank(src, true);
    let code = blank(src, false);
    let depths = inline_mod_depths(&code, module_path.len());
    let b = with_docs.as_bytes();
    let mut refs = Vec::new();
    let mut push = |offset: usize, target: String, path: String| {
        let target = ALIASES
            .iter()
            .find(|(old, _)| *old == target)
            .map_or(target, |(_, new)| (*new).to_owned());
        if target != own {
            refs.push(Reference {
                line: line_of(&with_docs, offset),
                target,
                path,
            });
        }
    };
    let mut i = 0;
    while let Some(p) = with_docs[i..].find("crate::") {
        let at = i + p;
        i = at + "crate::".len();
        if at > 0 && (is_ident(b[at - 1]) || b[at - 1] == b'$' || b[at - 1] == b':') {
            continue;
        }
        if !code[at..].starts_with("crate::") && !is_doc_link(&with_docs[..at]) {
            continue;
        }
        for (head, path) in heads_after_root(&b[i..], "crate") {
            push(at, head, path);
        }
    }
    let mut i = 0;
    while let Some(p) = with_docs[i..].find("super::") {
        let at = i + p;
        if at > 0 && (is_ident(b[at - 1]) || b[at - 1] == b':') {
            i = at + 1;
            continue;
        }
        let mut j = at;
        let mut ups = 0;
        while with_docs[j..].starts_with("super::") {
            ups += 1;
            j += "super::".len();
        }
        i = j;
        if !code[at..].starts_with("super::") && !is_doc_link(&with_docs[..at]) {
            continue;
        }
        let depth = depths[at.min(depths.len() - 1)];
        if ups >= depth {
            let root = vec!["super"; ups].join("::");
            for (head, path) in heads_after_root(&b[j..], &root) {
                push(at, head, path);
            }
        }
    }
    refs
}

/// `src/xr/tracked.rs` → `["xr", "tracked"]`; `src/xr/mod.rs` → `["xr"]`; `src/math.rs` →
/// `["math"]`. `None` for the crate root and the binary (`lib.rs`, `main.rs`).
fn module_path(rel: &Path) -> Option<Vec<String>> {
    let mut parts: Vec<String> = rel
        .iter()
        .map(|p| p.to_string_lossy().into_owned())
        .collect();
    let last = parts.pop()?;
    let stem = last.strip_suffix(".rs")?.to_owned();
    if parts.is_empty() && (stem == "lib" || stem == "main") {
        return None;
    }
    if stem != "mod" {
        parts.push(stem);
    }
    Some(parts)
}

type Table = BTreeMap<&'static str, BTreeSet<&'static str>>;

fn table() -> Table {
    ALLOWED
        .iter()
        .map(|(m, deps, _)| {
            let mut set: BTreeSet<&str> = deps.iter().copied().collect();
            set.extend(EVERYONE.iter().filter(|e| *e != m));
            (*m, set)
        })
        .collect()
}

/// The violations in one file, one line each.
fn check_file(display: &str, module_path: &[&str], src: &str, table: &Table) -> Vec<String> {
    let own = module_path[0];
    let Some(allowed) = table.get(own) else {
        return vec![format!(
            "{display}: module `{own}` has no row in the layer table; add it to ALLOWED in \
             tests/module_layers.rs (and DESIGN.md §2) with what it may use"
        )];
    };
    references(src, module_path)
        .into_iter()
        .filter(|r| !allowed.contains(r.target.as_str()))
        .map(|r| {
            format!(
                "{display}:{}: {own} may not import {} ({})",
                r.line, r.target, r.path
            )
        })
        .collect()
}

/// A cycle in `edges`, as `a → b → … → a`, if there is one.
fn find_cycle(edges: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit(
        n: &str,
        edges: &BTreeMap<String, BTreeSet<String>>,
        state: &mut BTreeMap<String, u8>,
        stack: &mut Vec<String>,
    ) -> Option<Vec<String>> {
        state.insert(n.to_owned(), 1);
        stack.push(n.to_owned());
        for m in edges.get(n).into_iter().flatten() {
            match state.get(m.as_str()).copied().unwrap_or(0) {
                1 => {
                    let k = stack.iter().position(|s| s == m).unwrap_or(0);
                    let mut cycle = stack[k..].to_vec();
                    cycle.push(m.clone());
                    return Some(cycle);
                }
                0 => {
                    if let Some(c) = visit(m, edges, state, stack) {
                        return Some(c);
                    }
                }
                _ => {}
            }
        }
        stack.pop();
        state.insert(n.to_owned(), 2);
        None
    }
    let mut state = BTreeMap::new();
    for n in edges.keys() {
        if state.get(n.as_str()).copied().unwrap_or(0) == 0 {
            let mut stack = Vec::new();
            if let Some(c) = visit(n, edges, &mut state, &mut stack) {
                return Some(c);
            }
        }
    }
    None
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let mut entries: Vec<_> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.expect("directory entry").path())
        .collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push(p);
        }
    }
}

#[test]
fn no_module_imports_from_a_layer_above_it() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let src = root.join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    assert!(files.len() > 50, "only {} files under src/", files.len());
    let table = table();
    let mut problems = Vec::new();
    let mut graph: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    let mut seen_references = 0;
    for f in &files {
        let rel = f.strip_prefix(&src).expect("under src");
        let Some(path) = module_path(rel) else {
            continue;
        };
        let path: Vec<&str> = path.iter().map(String::as_str).collect();
        let text = std::fs::read_to_string(f).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        let display = format!("src/{}", rel.display());
        problems.extend(check_file(&display, &path, &text, &table));
        for r in references(&text, &path) {
            seen_references += 1;
            graph
                .entry(path[0].to_owned())
                .or_default()
                .insert(r.target);
        }
    }
    // The scan must have seen the crate's real cross-module imports (a lexer bug that
    // blanked everything would pass vacuously).
    assert!(
        seen_references > 200,
        "only {seen_references} cross-module references found under src/"
    );
    assert!(
        graph
            .get("app")
            .is_some_and(|d| d.contains("rt") && d.contains("render")),
        "the app's imports of rt and render were not found: {graph:?}"
    );
    if let Some(cycle) = find_cycle(&graph) {
        problems.push(format!("import cycle: {}", cycle.join(" → ")));
    }
    assert!(
        problems.is_empty(),
        "{} layer violation(s) (table: tests/module_layers.rs ALLOWED, ../shared/DESIGN.md §2):\n{}",
        problems.len(),
        problems.join("\n")
    );
}

#[test]
fn the_allowed_table_is_acyclic_and_names_only_known_modules() {
    let table = table();
    for (m, deps) in &table {
        for d in deps {
            assert!(table.contains_key(d), "{m} may use `{d}`, which has no row");
        }
    }
    let edges: BTreeMap<String, BTreeSet<String>> = table
        .iter()
        .map(|(m, d)| (m.to_string(), d.iter().map(|s| s.to_string()).collect()))
        .collect();
    assert_eq!(find_cycle(&edges), None);
    // Exactly what DESIGN.md §2 and issue 9 require, spelled out.
    let may = |a: &str, b: &str| table[a].contains(b);
    for lower in [
        "math", "types", "geom", "grasp", "sim", "device", "render", "xr", "rt",
    ] {
        assert!(!may(lower, "app"), "{lower} may not import app");
    }
    assert!(!may("render", "sim") && !may("render", "bench") && !may("render", "rt"));
    assert!(!may("grasp", "sim") && !may("geom", "grasp") && !may("math", "geom"));
    assert!(table["gpu"].iter().all(|d| EVERYONE.contains(d)));
}

#[test]
fn an_upward_import_is_reported_with_file_line_and_path() {
    let table = table();
    let src = "//! The tracked controller.\n\nuse super::input::XrInput;\nuse crate::app::calibrate::{TrackedFrame, TrackedSource};\nuse crate::gpu::GpuContext;\n";
    assert_eq!(
        check_file("src/xr/tracked.rs", &["xr", "tracked"], src, &table),
        vec!["src/xr/tracked.rs:4: xr may not import app (crate::app::calibrate)".to_owned()]
    );
    // A path in code, a grouped use and a doc link are all references.
    let src = "use crate::{math::Pose, sim::World};\n/// Like [`crate::bench::thread_cpu_seconds`], not `crate::app::x`.\nfn f() { let _ = crate::sim::GROUND_INDEX; }\n/// See [the app](crate::app::live) and [`x`][crate::rt::tick].\n";
    assert_eq!(
        check_file("src/render/frame.rs", &["render", "frame"], src, &table),
        vec![
            "src/render/frame.rs:1: render may not import sim (crate::sim::World)".to_owned(),
            "src/render/frame.rs:2: render may not import bench (crate::bench::thread_cpu_seconds)"
                .to_owned(),
            "src/render/frame.rs:3: render may not import sim (crate::sim::GROUND_INDEX)"
                .to_owned(),
            "src/render/frame.rs:4: render may not import app (crate::app::live)".to_owned(),
            "src/render/frame.rs:4: render may not import rt (crate::rt::tick)".to_owned(),
        ]
    );
    // `super` climbing out of the top-level module, also from an inline test module.
    let src = "use super::super::app::live;\n#[cfg(test)]\nmod tests {\n    use super::super::super::super::sim::World;\n    use super::super::super::view;\n}\n";
    assert_eq!(
        check_file("src/render/frame/x.rs", &["render", "frame", "x"], src, &table),
        vec![
            "src/render/frame/x.rs:4: render may not import sim (super::super::super::super::sim::World)"
                .to_owned()
        ]
    );
    let src = "use super::super::app::live;\n";
    assert_eq!(
        check_file("src/render/frame.rs", &["render", "frame"], src, &table),
        vec![
            "src/render/frame.rs:1: render may not import app (super::super::app::live)".to_owned()
        ]
    );
}

#[test]
fn literals_comments_and_allowed_paths_are_not_violations() {
    let table = table();
    let src = r###"
// crate::app::x in a plain comment is prose.
/* and crate::sim::World in a block comment */
const A: &str = "crate::app::live";
const B: &str = r#"crate::sim "quoted" World"#;
const C: char = '"';
fn f<'a>(x: &'a str) -> &'a str { let _ = crate::math::Pose::IDENTITY; x }
pub(crate) fn g() { $crate::app::x(); }
use crate::gpu::GpuContext;
use crate::clock::thread_cpu_seconds;
"###;
    assert_eq!(
        check_file("src/render/x.rs", &["render", "x"], src, &table),
        Vec::<String>::new()
    );
    // A module the table does not know is reported, not silently allowed.
    assert_eq!(
        check_file(
            "src/plugins/mod.rs",
            &["plugins"],
            "use crate::take::Take;\n",
            &table
        )
        .len(),
        1
    );
}

#[test]
fn an_import_cycle_is_found() {
    let mut edges: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    edges.entry("app".into()).or_default().insert("xr".into());
    edges
        .entry("xr".into())
        .or_default()
        .insert("render".into());
    assert_eq!(find_cycle(&edges), None);
    edges
        .entry("render".into())
        .or_default()
        .insert("app".into());
    assert_eq!(
        find_cycle(&edges),
        Some(vec![
            "app".into(),
            "xr".into(),
            "render".into(),
            "app".into()
        ])
    );
}
