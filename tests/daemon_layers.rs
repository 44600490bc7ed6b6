//! The files of `src/daemon/` import each other without a cycle (issue 10): a reader can follow
//! a frame downstream without turning back. The graph is every `super::X`, `super::{X, …}` and
//! `crate::daemon::X` in a file's code (comments left out); a cycle is a strongly connected
//! component of more than one file.

use std::collections::BTreeMap;
use std::path::Path;

fn code(text: &str) -> String {
    text.lines().map(|l| l.split("//").next().unwrap_or("")).collect::<Vec<_>>().join("\n")
}

fn idents_after(code: &str, prefix: &str, out: &mut Vec<String>) {
    for (i, _) in code.match_indices(prefix) {
        let rest = &code[i + prefix.len()..];
        let group = match rest.strip_prefix('{') {
            Some(g) => g.split('}').next().unwrap_or(""),
            None => rest,
        };
        for part in group.split(',') {
            let name: String = part.trim().chars().take_while(|c| c.is_ascii_lowercase() || *c == '_').collect();
            if !name.is_empty() {
                out.push(name);
            }
            if !rest.starts_with('{') {
                break;
            }
        }
    }
}

fn graph(dir: &Path) -> BTreeMap<String, Vec<String>> {
    let mods: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| e.unwrap().path().file_stem().map(|s| s.to_string_lossy().into_owned()))
        .filter(|m| m != "mod")
        .collect();
    let mut g = BTreeMap::new();
    for m in &mods {
        let text = code(&std::fs::read_to_string(dir.join(format!("{m}.rs"))).unwrap());
        let mut deps = Vec::new();
        idents_after(&text, "super::", &mut deps);
        idents_after(&text, "crate::daemon::", &mut deps);
        deps.retain(|d| d != m && mods.contains(d));
        deps.sort();
        deps.dedup();
        g.insert(m.clone(), deps);
    }
    g
}

/// Files that reach `from` back from one of its dependencies.
fn cycle_through(g: &BTreeMap<String, Vec<String>>, from: &str) -> Option<Vec<String>> {
    let mut stack: Vec<(String, Vec<String>)> = g[from].iter().map(|d| (d.clone(), vec![from.to_string()])).collect();
    let mut seen = std::collections::BTreeSet::new();
    while let Some((m, mut path)) = stack.pop() {
        path.push(m.clone());
        if m == from {
            return Some(path);
        }
        if seen.insert(m.clone()) {
            for d in &g[&m] {
                stack.push((d.clone(), path.clone()));
            }
        }
    }
    None
}

#[test]
fn daemon_files_import_each_other_without_a_cycle() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("src/daemon");
    let g = graph(&dir);
    assert!(g.len() > 10, "{g:?}");
    assert!(g["server"].contains(&"call".to_string()), "the graph sees imports: {g:?}");
    for m in g.keys() {
        assert_eq!(cycle_through(&g, m), None, "an import cycle through {m}");
    }
}
