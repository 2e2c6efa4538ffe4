//! The crate's module graph (docs/design.md, "The core's module graph") is acyclic: each
//! top-level module's `crate::` paths, outside comments and test modules, name only modules
//! below it.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// Source files of each top-level module (`src/name.rs` or `src/name/**.rs`).
fn modules() -> BTreeMap<String, Vec<String>> {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut out: BTreeMap<String, Vec<String>> = BTreeMap::new();
    fn files(dir: &Path, acc: &mut Vec<String>) {
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                files(&path, acc);
            } else if path.extension().is_some_and(|e| e == "rs") {
                acc.push(std::fs::read_to_string(&path).unwrap());
            }
        }
    }
    for entry in std::fs::read_dir(&src).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_stem().unwrap().to_string_lossy().into_owned();
        if name == "lib" {
            continue;
        }
        let mut texts = vec![];
        if path.is_dir() {
            files(&path, &mut texts);
        } else {
            texts.push(std::fs::read_to_string(&path).unwrap());
        }
        out.entry(name).or_default().extend(texts);
    }
    out
}

/// The modules a source text names by `crate::name`, without comments and test modules.
fn uses(text: &str, known: &BTreeSet<String>) -> BTreeSet<String> {
    let code = text.split("#[cfg(test)]").next().unwrap();
    let mut out = BTreeSet::new();
    for line in code.lines() {
        let line = line.split("//").next().unwrap();
        for part in line.split("crate::").skip(1) {
            let name: String = part.chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect();
            if known.contains(&name) {
                out.insert(name);
            }
        }
    }
    out
}

fn graph() -> BTreeMap<String, BTreeSet<String>> {
    let modules = modules();
    let known: BTreeSet<String> = modules.keys().cloned().collect();
    modules
        .iter()
        .map(|(name, texts)| {
            let mut edges: BTreeSet<String> = texts.iter().flat_map(|t| uses(t, &known)).collect();
            edges.remove(name);
            (name.clone(), edges)
        })
        .collect()
}

/// A cycle through the graph, if there is one (depth-first search).
fn cycle(graph: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit(
        node: &str,
        graph: &BTreeMap<String, BTreeSet<String>>,
        path: &mut Vec<String>,
        done: &mut BTreeSet<String>,
    ) -> Option<Vec<String>> {
        if let Some(at) = path.iter().position(|n| n == node) {
            let mut c = path[at..].to_vec();
            c.push(node.to_string());
            return Some(c);
        }
        if done.contains(node) {
            return None;
        }
        path.push(node.to_string());
        for next in &graph[node] {
            if let Some(c) = visit(next, graph, path, done) {
                return Some(c);
            }
        }
        path.pop();
        done.insert(node.to_string());
        None
    }
    let mut done = BTreeSet::new();
    graph.keys().find_map(|n| visit(n, graph, &mut vec![], &mut done))
}

#[test]
fn the_module_graph_has_no_cycle() {
    let g = graph();
    assert!(g.len() >= 16, "{:?}", g.keys());
    assert_eq!(cycle(&g), None, "{g:#?}");
}

#[test]
fn the_ground_is_a_leaf_and_the_equations_know_no_law() {
    let g = graph();
    assert!(g["ground"].is_empty(), "ground uses {:?}", g["ground"]);
    for module in ["model", "params"] {
        for above in ["contact", "system", "driver", "record", "run", "simulate"] {
            assert!(!g[module].contains(above), "{module} uses {above}");
        }
    }
    // Recording is a sink below the run's types and the driver.
    for above in ["driver", "run", "simulate", "stops"] {
        assert!(!g["record"].contains(above), "record uses {above}");
    }
    assert!(!g["run"].contains("driver") && !g["run"].contains("simulate"), "{:?}", g["run"]);
}

/// The checker finds a cycle where there is one.
#[test]
fn a_cycle_is_found() {
    let mut g = graph();
    g.get_mut("ground").unwrap().insert("model".into());
    let c = cycle(&g).expect("model → ground → model");
    assert!(c.contains(&"ground".to_string()) && c.contains(&"model".to_string()), "{c:?}");
}

/// The graph as docs/design.md draws it (`cargo test --test module_graph -- --nocapture`).
#[test]
fn print_the_graph() {
    for (module, edges) in graph() {
        println!("{module} -> {}", edges.into_iter().collect::<Vec<_>>().join(", "));
    }
}
