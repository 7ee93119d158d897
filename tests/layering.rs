//! The module layering of `docs/architecture.md`, checked: every `crate::` path in the
//! library's non-test code must name a module its module may import (the table between the
//! `layers` markers of `docs/architecture.md`), no module's files may import each other in a
//! circle, and only the workbench may use the GUI toolkit.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The may-import table: top-level module -> the top-level modules it may use.
fn table() -> BTreeMap<String, BTreeSet<String>> {
    let doc =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/architecture.md"))
            .expect("docs/architecture.md");
    let start = doc
        .find("<!-- layers -->")
        .expect("the `<!-- layers -->` marker");
    let end = doc
        .find("<!-- /layers -->")
        .expect("the `<!-- /layers -->` marker");
    let mut out = BTreeMap::new();
    for line in doc[start..end].lines() {
        let line = line.trim();
        let Some((module, uses)) = line.split_once(':') else {
            continue;
        };
        if module.starts_with('`') || module.contains(' ') {
            continue;
        }
        let uses = uses.split_whitespace().map(str::to_owned).collect();
        assert!(
            out.insert(module.to_owned(), uses).is_none(),
            "{module} listed twice in the layers table"
        );
    }
    out
}

/// Every `.rs` file under `dir`.
fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).expect("src/") {
        let path = entry.expect("dir entry").path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// `src/vision/pose/side.rs` -> `["vision", "pose", "side"]`; `mod.rs` names its folder.
fn module_path(src: &Path, file: &Path) -> Vec<String> {
    let rel = file.strip_prefix(src).expect("under src");
    let mut parts: Vec<String> = rel
        .iter()
        .map(|p| p.to_string_lossy().trim_end_matches(".rs").to_owned())
        .collect();
    if parts.last().is_some_and(|p| p == "mod") {
        parts.pop();
    }
    parts
}

/// The file's text without comments, string literals and `#[cfg(test)]` items.
fn code_without_tests(text: &str) -> String {
    let mut out = String::new();
    let mut skip_depth: Option<i32> = None;
    let mut depth = 0;
    let mut pending_test = false;
    for line in text.lines() {
        let code = line.split("//").next().unwrap_or("");
        let trimmed = code.trim();
        if trimmed.starts_with("#[cfg(test)]") {
            pending_test = true;
            continue;
        }
        let opens = code.matches('{').count() as i32;
        let closes = code.matches('}').count() as i32;
        if pending_test && skip_depth.is_none() && !trimmed.is_empty() {
            pending_test = false;
            if opens > closes {
                skip_depth = Some(depth);
            } else {
                continue;
            }
        }
        depth += opens - closes;
        if let Some(d) = skip_depth {
            if depth <= d {
                skip_depth = None;
            }
            continue;
        }
        out.push_str(code);
        out.push('\n');
    }
    out
}

/// The crate paths a file's code names: `crate::a::b` and, resolved, `super::x`.
fn crate_paths(code: &str, module: &[String]) -> Vec<Vec<String>> {
    let mut out = Vec::new();
    let words = |rest: &str| -> Vec<String> {
        rest.split("::")
            .map(|w| {
                w.chars()
                    .take_while(|c| c.is_alphanumeric() || *c == '_')
                    .collect::<String>()
            })
            .take_while(|w| !w.is_empty() && w.chars().next().is_some_and(char::is_lowercase))
            .collect()
    };
    for (i, _) in code.match_indices("crate::") {
        if i > 0 && code[..i].ends_with(|c: char| c.is_alphanumeric() || c == '_') {
            continue;
        }
        out.push(words(&code[i + 7..]));
    }
    for (i, _) in code.match_indices("super::") {
        if i > 0 && code[..i].ends_with(|c: char| c.is_alphanumeric() || c == '_' || c == ':') {
            continue;
        }
        // `super` from a file is its parent module (from `mod.rs` the folder's parent).
        let mut base: Vec<String> = module.to_vec();
        let mut rest = &code[i..];
        while let Some(r) = rest.strip_prefix("super::") {
            base.pop();
            rest = r;
        }
        let mut path = base;
        path.extend(words(rest));
        out.push(path);
    }
    out
}

struct Library {
    /// Module path of each file, and the crate paths its code names.
    files: Vec<(Vec<String>, Vec<Vec<String>>, String)>,
}

fn library() -> Library {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut paths = Vec::new();
    rust_files(&src, &mut paths);
    paths.sort();
    let mut files = Vec::new();
    for file in paths {
        let module = module_path(&src, &file);
        if module
            .first()
            .is_some_and(|m| m == "bin" || m == "main" || m == "lib")
        {
            continue;
        }
        let text = std::fs::read_to_string(&file).expect("source file");
        let code = code_without_tests(&text);
        let used = crate_paths(&code, &module);
        files.push((module, used, code));
    }
    Library { files }
}

#[test]
fn every_module_imports_only_what_the_layers_table_allows() {
    let table = table();
    let lib = library();
    let mut errors = Vec::new();
    for (module, used, _) in &lib.files {
        let top = &module[0];
        let Some(allowed) = table.get(top) else {
            errors.push(format!("module `{top}` is not in the layers table"));
            continue;
        };
        for path in used {
            let Some(target) = path.first() else { continue };
            if target == top || target == "self" {
                continue;
            }
            if !allowed.contains(target) {
                errors.push(format!(
                    "{} uses crate::{} but `{top}` may not import `{target}`",
                    module.join("::"),
                    path.join("::")
                ));
            }
        }
    }
    errors.sort();
    errors.dedup();
    assert!(errors.is_empty(), "layering broken:\n{}", errors.join("\n"));
}

#[test]
fn the_layers_table_itself_has_no_circle() {
    let table = table();
    let mut state: BTreeMap<&str, u8> = BTreeMap::new();
    fn visit<'a>(
        m: &'a str,
        table: &'a BTreeMap<String, BTreeSet<String>>,
        state: &mut BTreeMap<&'a str, u8>,
        stack: &mut Vec<&'a str>,
    ) {
        match state.get(m) {
            Some(2) => return,
            Some(1) => panic!("circle in the layers table: {} -> {m}", stack.join(" -> ")),
            _ => {}
        }
        state.insert(m, 1);
        stack.push(m);
        for next in table.get(m).into_iter().flatten() {
            visit(next, table, state, stack);
        }
        stack.pop();
        state.insert(m, 2);
    }
    for m in table.keys() {
        visit(m, &table, &mut state, &mut Vec::new());
    }
}

#[test]
fn no_two_files_of_a_module_import_each_other_in_a_circle() {
    let lib = library();
    let known: BTreeSet<Vec<String>> = lib.files.iter().map(|(m, _, _)| m.clone()).collect();
    // Each file's imports, resolved to the longest known module path.
    let mut graph: BTreeMap<Vec<String>, BTreeSet<Vec<String>>> = BTreeMap::new();
    for (module, used, _) in &lib.files {
        let edges = graph.entry(module.clone()).or_default();
        for path in used {
            let mut p = path.clone();
            while !p.is_empty() && !known.contains(&p) {
                p.pop();
            }
            // A module's own parent (`mod.rs`) and its children are one file each; an import
            // of the file itself is no edge.
            if !p.is_empty() && p != *module {
                edges.insert(p);
            }
        }
    }
    let mut state: BTreeMap<Vec<String>, u8> = BTreeMap::new();
    let mut circles = Vec::new();
    fn visit(
        m: &Vec<String>,
        graph: &BTreeMap<Vec<String>, BTreeSet<Vec<String>>>,
        state: &mut BTreeMap<Vec<String>, u8>,
        stack: &mut Vec<Vec<String>>,
        circles: &mut Vec<String>,
    ) {
        match state.get(m) {
            Some(2) => return,
            Some(1) => {
                let from = stack.iter().position(|s| s == m).unwrap_or(0);
                let names: Vec<String> = stack[from..]
                    .iter()
                    .chain(std::iter::once(m))
                    .map(|s| s.join("::"))
                    .collect();
                circles.push(names.join(" -> "));
                return;
            }
            _ => {}
        }
        state.insert(m.clone(), 1);
        stack.push(m.clone());
        for next in graph.get(m).into_iter().flatten() {
            // A parent module re-exporting its children is not a circle with them.
            if next.starts_with(m) || m.starts_with(next) {
                continue;
            }
            visit(next, graph, state, stack, circles);
        }
        stack.pop();
        state.insert(m.clone(), 2);
    }
    for m in graph.keys() {
        visit(m, &graph, &mut state, &mut Vec::new(), &mut circles);
    }
    assert!(
        circles.is_empty(),
        "import circles:\n{}",
        circles.join("\n")
    );
}

#[test]
fn only_the_workbench_uses_the_gui_toolkit() {
    let lib = library();
    let mut offenders = Vec::new();
    for (module, _, code) in &lib.files {
        if module[0] == "gui" {
            continue;
        }
        for toolkit in ["egui", "eframe", "egui_plot", "rfd"] {
            if code.contains(&format!("{toolkit}::")) {
                offenders.push(format!("{} uses {toolkit}", module.join("::")));
            }
        }
    }
    assert!(offenders.is_empty(), "{}", offenders.join("\n"));
}
