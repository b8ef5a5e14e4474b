//! The crate's layering (docs/architecture.md), checked on its source: the graph of which
//! top-level module uses which (`crate::x` paths outside comments and `#[cfg(test)]` modules)
//! has no cycle, no module below the file layer (`io`) or the job uses them, and the physics
//! modules know nothing of the output layer (no use of `log`, `scene` or `plot`, no mention of
//! topics, MCAP or Foxglove in their code).

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// Modules allowed to use `io` (they sit above it: the job, the command-line helpers and the
/// crate root's re-exports).
const ABOVE_IO: [&str; 3] = ["job", "cli", "lib"];

/// Top-level module of a source file under `src/` (`None` for the binaries).
fn module_of(rel: &Path) -> Option<String> {
    let first = rel.components().next()?.as_os_str().to_str()?.to_string();
    if first == "bin" {
        return None;
    }
    Some(first.trim_end_matches(".rs").to_string())
}

/// The module behind a name used as `crate::NAME`: a root re-export (src/lib.rs) counts as a use
/// of the module it comes from; a module is itself.
fn root_module(name: &str) -> &str {
    match name {
        "Model" | "ModelForm" | "SpeedRange" => "io",
        "RfaSpec" => "case",
        "TypicalSection" => "section",
        "Structure" => "structure",
        "AeroelasticSystem" => "system",
        "UnitSystem" => "units",
        "DEFAULT_MODEL" => "lib",
        n if n.ends_with("Error") => "error",
        n => n,
    }
}

/// A file's code: its lines without comments, its test module left out.
fn code_lines(text: &str) -> impl Iterator<Item = &str> {
    let code = match text.find("#[cfg(test)]") {
        Some(i) => &text[..i],
        None => text,
    };
    code.lines().map(|l| l.split("//").next().unwrap_or(""))
}

/// The `crate::x` modules a file's code uses (comments and test modules left out).
fn uses(text: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    for line in code_lines(text) {
        let mut rest = line;
        while let Some(i) = rest.find("crate::") {
            rest = &rest[i + "crate::".len()..];
            let name: String = rest
                .chars()
                .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                .collect();
            if !name.is_empty() {
                out.insert(root_module(&name).to_string());
            }
        }
    }
    out
}

/// Every source file under `src/` with its top-level module (the binaries left out).
fn sources() -> Vec<(String, String)> {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut out = Vec::new();
    let mut stack = vec![src.clone()];
    while let Some(dir) = stack.pop() {
        for e in std::fs::read_dir(&dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "rs") {
                let Some(m) = module_of(p.strip_prefix(&src).unwrap()) else {
                    continue;
                };
                out.push((m, std::fs::read_to_string(&p).unwrap()));
            }
        }
    }
    out
}

fn graph() -> BTreeMap<String, BTreeSet<String>> {
    let mut g: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for (m, text) in sources() {
        let used = uses(&text);
        let entry = g.entry(m.clone()).or_default();
        entry.extend(used.into_iter().filter(|u| *u != m));
    }
    g
}

/// The modules that build and describe the physics: the system, its builders and parts.
const PHYSICS: [&str; 5] = ["system", "section", "wing", "structure", "aero"];

/// The output layer, which the physics must not know.
const OUTPUT_LAYER: [&str; 3] = ["log", "scene", "plot"];

/// Words of the output layer that physics code (comments aside) must not contain: how a
/// system's outputs are grouped into messages is the output layer's (`log::topics`).
const OUTPUT_WORDS: [&str; 4] = ["topic", "mcap", "foxglove", "schema"];

/// The output-layer words in a file's code (comments and test modules left out).
fn output_words(text: &str) -> BTreeSet<&'static str> {
    code_lines(text)
        .flat_map(|line| {
            let line = line.to_lowercase();
            OUTPUT_WORDS
                .iter()
                .filter(move |w| line.contains(**w))
                .copied()
                .collect::<Vec<_>>()
        })
        .collect()
}

/// A cycle through `start`, if any (depth-first search).
fn cycle_from(g: &BTreeMap<String, BTreeSet<String>>, start: &str) -> Option<Vec<String>> {
    fn walk(
        g: &BTreeMap<String, BTreeSet<String>>,
        start: &str,
        at: &str,
        path: &mut Vec<String>,
        seen: &mut BTreeSet<String>,
    ) -> bool {
        for next in g.get(at).into_iter().flatten() {
            if next == start {
                path.push(next.clone());
                return true;
            }
            if seen.insert(next.clone()) {
                path.push(next.clone());
                if walk(g, start, next, path, seen) {
                    return true;
                }
                path.pop();
            }
        }
        false
    }
    let mut path = vec![start.to_string()];
    let mut seen = BTreeSet::new();
    walk(g, start, start, &mut path, &mut seen).then_some(path)
}

#[test]
fn the_module_graph_has_no_cycle() {
    let g = graph();
    assert!(g.len() > 20, "the source was found: {:?}", g.keys());
    let cycles: Vec<Vec<String>> = g.keys().filter_map(|m| cycle_from(&g, m)).collect();
    assert!(cycles.is_empty(), "import cycles: {cycles:?}");
}

#[test]
fn nothing_below_the_file_layer_uses_it() {
    let g = graph();
    let offenders: Vec<&String> = g
        .iter()
        .filter(|(m, used)| !ABOVE_IO.contains(&m.as_str()) && *m != "io" && used.contains("io"))
        .map(|(m, _)| m)
        .collect();
    assert!(
        offenders.is_empty(),
        "modules below io that use it: {offenders:?}"
    );
}

#[test]
fn the_physics_knows_nothing_of_the_output_layer() {
    let g = graph();
    for m in PHYSICS {
        let used = g.get(m).unwrap_or_else(|| panic!("module {m} was found"));
        let output: Vec<&&str> = OUTPUT_LAYER.iter().filter(|o| used.contains(**o)).collect();
        assert!(output.is_empty(), "{m} uses the output layer: {output:?}");
    }
    let mut mentions = Vec::new();
    for (m, text) in sources() {
        if PHYSICS.contains(&m.as_str()) {
            let words = output_words(&text);
            if !words.is_empty() {
                mentions.push((m, words));
            }
        }
    }
    assert!(
        mentions.is_empty(),
        "physics code that mentions the output layer: {mentions:?}"
    );
}

/// The checker finds what it looks for: a made-up cycle and a use inside a comment.
#[test]
fn the_checker_sees_a_cycle_and_ignores_comments() {
    assert!(uses("// crate::io::x\n/// [`crate::case`]\nfn f() {}").is_empty());
    assert_eq!(
        uses("use crate::rfa::Fit;\nlet x = crate::linalg::f();\nfn g(m: &crate::Model) {}"),
        ["io", "linalg", "rfa"]
            .iter()
            .map(|s| s.to_string())
            .collect()
    );
    let mut g = BTreeMap::new();
    g.insert("a".to_string(), BTreeSet::from(["b".to_string()]));
    g.insert("b".to_string(), BTreeSet::from(["a".to_string()]));
    assert_eq!(
        cycle_from(&g, "a"),
        Some(vec!["a".into(), "b".into(), "a".into()])
    );
    g.insert("b".to_string(), BTreeSet::new());
    assert_eq!(cycle_from(&g, "a"), None);
    // Output-layer words in code are found, in comments and tests not.
    assert_eq!(
        output_words("let t = Topic { schema };\n// an MCAP log\n#[cfg(test)]\nfn mcap() {}"),
        BTreeSet::from(["schema", "topic"])
    );
}
