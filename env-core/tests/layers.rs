//! The crate's layers are its folders, and no file imports from a layer above its own
//! (ARCHITECTURE.md, "Layers"): `error` (0) ← `physics/` (1) ← `task/` (2) ← `env/` (3) ←
//! `vec/` (4); `lib.rs` only declares the layers and re-exports the old flat paths. Inside the
//! crate every path names its layer (`crate::physics::rover`, not the root's `crate::rover`
//! alias), so the check can read it; and no two modules import each other (a module may use its
//! parent's items, as a folder's files use what its `mod.rs` declares).
//!
//! The check reads the source as text (comments skipped): every `crate::…`, `super::…` and
//! `self::…` path is resolved to the module it names.

// A test: a failed read of its own source tree should fail it loudly.
#![allow(clippy::unwrap_used)]

use std::collections::{BTreeMap, BTreeSet};
use std::fs;
use std::path::{Path, PathBuf};

/// The layers, bottom first.
const LAYERS: [&str; 5] = ["error", "physics", "task", "env", "vec"];

/// A module's path from the crate root (`["physics", "rover", "contact"]`; `[]` for lib.rs).
type ModPath = Vec<String>;

fn layer_of(module: &[String]) -> Option<usize> {
    let top = module.first()?;
    LAYERS.iter().position(|l| l == top)
}

/// The module path of a source file under `src`.
fn module_of(src: &Path, file: &Path) -> ModPath {
    let rel = file.strip_prefix(src).unwrap_or(file);
    let mut parts: Vec<String> = rel
        .components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect();
    let last = parts.pop().unwrap_or_default();
    let stem = last.trim_end_matches(".rs");
    if stem != "mod" && stem != "lib" {
        parts.push(stem.to_string());
    }
    parts
}

/// The source without comments (line comments, doc comments and block comments) and without
/// string literals' contents, so that a path in a doc link or a message is not an import.
fn code_only(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let b = text.as_bytes();
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'/' && b.get(i + 1) == Some(&b'/') {
            while i < b.len() && b[i] != b'\n' {
                i += 1;
            }
        } else if b[i] == b'/' && b.get(i + 1) == Some(&b'*') {
            i += 2;
            while i + 1 < b.len() && !(b[i] == b'*' && b[i + 1] == b'/') {
                i += 1;
            }
            i += 2;
        } else if b[i] == b'"' {
            // A string (raw strings with hashes are rare in the core; their bodies hold no `"`).
            i += 1;
            while i < b.len() && b[i] != b'"' {
                if b[i] == b'\\' {
                    i += 1;
                }
                i += 1;
            }
            i += 1;
            out.push_str("\"\"");
        } else if b[i] == b'\'' && b.get(i + 2) == Some(&b'\'') {
            // A char literal such as '{' (lifetimes have no closing quote).
            i += 3;
            out.push_str("' '");
        } else {
            let ch = text[i..].chars().next().unwrap_or(' ');
            out.push(ch);
            i += ch.len_utf8();
        }
    }
    out
}

/// The paths a source names, each as its segments (`crate::physics::{rover::Rover, soil}` gives
/// `[crate, physics, rover, Rover]` and `[crate, physics, soil]`).
fn paths_in(code: &str) -> Vec<Vec<String>> {
    fn ident_at(s: &str) -> (&str, &str) {
        let end = s
            .find(|c: char| !(c.is_alphanumeric() || c == '_'))
            .unwrap_or(s.len());
        (&s[..end], &s[end..])
    }
    /// Expands `prefix::rest`, where rest is `ident(::…)*` or a `{…}` group.
    fn expand(prefix: Vec<String>, rest: &str, out: &mut Vec<Vec<String>>) {
        let rest = rest.trim_start();
        if let Some(group) = rest.strip_prefix('{') {
            let mut depth = 0;
            let mut start = 0;
            for (k, c) in group.char_indices() {
                match c {
                    '{' => depth += 1,
                    '}' if depth == 0 => {
                        expand(prefix.clone(), &group[start..k], out);
                        return;
                    }
                    '}' => depth -= 1,
                    ',' if depth == 0 => {
                        expand(prefix.clone(), &group[start..k], out);
                        start = k + 1;
                    }
                    _ => {}
                }
            }
            return;
        }
        let (id, after) = ident_at(rest);
        if id.is_empty() {
            if !prefix.is_empty() {
                out.push(prefix);
            }
            return;
        }
        let mut path = prefix;
        path.push(id.to_string());
        match after.trim_start().strip_prefix("::") {
            Some(more) => expand(path, more, out),
            None => out.push(path),
        }
    }
    let mut out = Vec::new();
    for start in ["crate::", "super::", "self::"] {
        let mut from = 0;
        while let Some(k) = code[from..].find(start) {
            let at = from + k;
            from = at + start.len();
            let boundary = at == 0 || {
                let c = code[..at].chars().next_back().unwrap_or(' ');
                !(c.is_alphanumeric() || c == '_' || c == ':')
            };
            if boundary {
                let head = start.trim_end_matches("::").to_string();
                expand(vec![head], &code[from..], &mut out);
            }
        }
    }
    out
}

/// What a path resolves to, seen from `module`: the module it names (the longest prefix that is
/// a module of the crate), or an error for a path through the crate root's re-exports.
fn resolve(
    module: &[String],
    path: &[String],
    modules: &BTreeSet<ModPath>,
) -> Result<ModPath, String> {
    let mut base: ModPath = Vec::new();
    let mut segments = path.iter().peekable();
    match segments.next().map(String::as_str) {
        Some("crate") => {}
        Some("self") => base = module.to_vec(),
        Some("super") => {
            // `super` is the parent module (a `mod.rs` file is its folder's module).
            base = module.to_vec();
            base.pop();
            while segments.peek().map(|s| s.as_str()) == Some("super") {
                segments.next();
                base.pop();
            }
        }
        _ => return Err("not a crate path".into()),
    }
    let rest: Vec<&String> = segments.collect();
    let mut target = base.clone();
    for s in &rest {
        let mut next = target.clone();
        next.push((*s).clone());
        if modules.contains(&next) {
            target = next;
        } else {
            break;
        }
    }
    if target.is_empty() {
        let first = rest.first().map_or("", |s| s.as_str());
        if first != "*" && !first.is_empty() {
            return Err(format!(
                "`{}` goes through the crate root's re-exports: name its layer's path",
                path.join("::")
            ));
        }
    }
    Ok(target)
}

/// Checks every file: its layer, the layers it imports, and import cycles. Returns the
/// violations, one line each.
fn check(files: &BTreeMap<PathBuf, (ModPath, String)>) -> Vec<String> {
    let modules: BTreeSet<ModPath> = files.values().map(|(m, _)| m.clone()).collect();
    let mut problems = Vec::new();
    let mut edges: BTreeMap<ModPath, BTreeSet<ModPath>> = BTreeMap::new();
    for (file, (module, text)) in files {
        if module.is_empty() {
            continue; // lib.rs: the layers and the re-exported flat paths
        }
        let Some(own) = layer_of(module) else {
            problems.push(format!(
                "{}: not in a layer folder ({})",
                file.display(),
                LAYERS.join(", ")
            ));
            continue;
        };
        let code = code_only(text);
        for path in paths_in(&code) {
            let target = match resolve(module, &path, &modules) {
                Ok(t) => t,
                Err(e) => {
                    problems.push(format!("{}: {e}", file.display()));
                    continue;
                }
            };
            if let Some(l) = layer_of(&target)
                && l > own
            {
                problems.push(format!(
                    "{}: imports `{}` from layer {} ({}), above its own, {} ({})",
                    file.display(),
                    path.join("::"),
                    l,
                    LAYERS[l],
                    own,
                    LAYERS[own]
                ));
            }
            let is_ancestor = target.len() < module.len() && module.starts_with(&target);
            if target != *module && !is_ancestor && !target.is_empty() {
                edges.entry(module.clone()).or_default().insert(target);
            }
        }
    }
    // Cycles: a depth-first search over the module graph.
    fn visit(
        m: &ModPath,
        edges: &BTreeMap<ModPath, BTreeSet<ModPath>>,
        state: &mut BTreeMap<ModPath, u8>,
        stack: &mut Vec<ModPath>,
        problems: &mut Vec<String>,
    ) {
        state.insert(m.clone(), 1);
        stack.push(m.clone());
        for t in edges.get(m).into_iter().flatten() {
            match state.get(t).copied().unwrap_or(0) {
                0 => visit(t, edges, state, stack, problems),
                1 => {
                    let from = stack.iter().position(|s| s == t).unwrap_or(0);
                    let cycle: Vec<String> = stack[from..]
                        .iter()
                        .chain(std::iter::once(t))
                        .map(|p| p.join("::"))
                        .collect();
                    problems.push(format!("import cycle: {}", cycle.join(" → ")));
                }
                _ => {}
            }
        }
        stack.pop();
        state.insert(m.clone(), 2);
    }
    let mut state = BTreeMap::new();
    let mut stack = Vec::new();
    for m in edges.keys() {
        if state.get(m).copied().unwrap_or(0) == 0 {
            visit(m, &edges, &mut state, &mut stack, &mut problems);
        }
    }
    problems
}

fn read_tree(src: &Path) -> BTreeMap<PathBuf, (ModPath, String)> {
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
        let mut entries: Vec<PathBuf> = fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .collect();
        entries.sort();
        for p in entries {
            if p.is_dir() {
                walk(&p, out);
            } else if p.extension().is_some_and(|e| e == "rs") {
                out.push(p);
            }
        }
    }
    let mut paths = Vec::new();
    walk(src, &mut paths);
    paths
        .into_iter()
        .map(|p| {
            let text = fs::read_to_string(&p).unwrap();
            let rel = p.strip_prefix(src).unwrap_or(&p).to_path_buf();
            (rel, (module_of(src, &p), text))
        })
        .collect()
}

#[test]
fn no_file_imports_from_a_layer_above_its_own() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let files = read_tree(&src);
    assert!(files.len() > 30, "read {} files", files.len());
    let problems = check(&files);
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

#[test]
fn the_check_reports_an_upward_import_a_root_alias_and_a_cycle() {
    let file = |module: &[&str], text: &str| {
        let m: ModPath = module.iter().map(|s| s.to_string()).collect();
        (
            PathBuf::from(format!("{}.rs", m.join("/"))),
            (m, text.to_string()),
        )
    };
    let files: BTreeMap<_, _> = [
        file(&["error"], ""),
        file(&["physics"], ""),
        file(&["task"], ""),
        file(&["env"], ""),
        file(&["vec"], ""),
        file(
            &["physics", "rover"],
            "use crate::error::Result;\n// crate::env::Env in a comment is fine\n\
             use crate::{env::Env, physics::soil::Soil};\nfn f() { let _ = \"crate::vec\"; }",
        ),
        file(&["physics", "soil"], "use crate::rover::Rover;"),
        file(&["task", "a"], "use crate::task::b::X;"),
        file(&["task", "b"], "use super::a::Y;"),
    ]
    .into_iter()
    .collect();
    let problems = check(&files);
    let joined = problems.join("\n");
    assert!(
        joined.contains("physics/rover.rs: imports `crate::env::Env` from layer 3"),
        "{joined}"
    );
    assert!(
        joined.contains("`crate::rover::Rover` goes through the crate root"),
        "{joined}"
    );
    assert!(
        joined.contains("import cycle: task::a → task::b → task::a"),
        "{joined}"
    );
    assert_eq!(problems.len(), 3, "{joined}");
}
