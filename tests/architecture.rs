//! The shape of the source tree, checked: the top-level modules import only those below
//! them in [`LAYERS`], no two modules of one folder import each other, and no source file
//! holds more than [`MAX_LINES`] lines of code (its tests apart) unless [`LONG`] says why
//! its one job takes them. docs/architecture.md carries the import table this test makes,
//! between its `<!-- imports -->` markers: the test fails when the two differ.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The top-level modules, lowest first: each may import only those before it.
const LAYERS: &[&str] = &[
    "table",
    "richardson",
    "profile",
    "files",
    "plot",
    "kernel",
    "lattice",
    "flows",
    "neighbours",
    "operators",
    "bc",
    "ppe",
    "steps",
    "solver",
    "error",
    "measure",
    "backend",
    "output",
    "parallel",
    "study",
    "report",
    "cli",
];

const MAX_LINES: usize = 600;

/// Files whose one job is longer: (path, why).
const LONG: &[(&str, &str)] = &[(
    "src/backend/cuda/device.rs",
    "the device layer over cudarc's driver API: context, streams, events, buffers",
)];

fn files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// `src/a/b.rs` → ["a", "b"]; `src/a/mod.rs` → ["a"]; `src/lib.rs` → [].
fn module_of(src: &Path, f: &Path) -> Vec<String> {
    let rel = f.strip_prefix(src).unwrap().with_extension("");
    let mut parts: Vec<String> = rel
        .components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect();
    if parts
        .last()
        .is_some_and(|l| l == "mod" || l == "lib" || l == "main")
    {
        parts.pop();
    }
    parts
}

/// The code of a file: its test module and comments left out.
fn code(text: &str) -> String {
    let text = text.split("\n#[cfg(test)]").next().unwrap_or(text);
    text.lines()
        .map(|l| l.split("//").next().unwrap_or(""))
        .collect::<Vec<_>>()
        .join("\n")
}

/// The modules a file's code names: `crate::a::b` (the longest known prefix), and
/// `super::x`, `super::{x, y}` resolved against the file's parent.
fn references(code: &str, me: &[String], known: &BTreeSet<Vec<String>>) -> BTreeSet<Vec<String>> {
    let mut out = BTreeSet::new();
    let ident = |s: &str| -> Vec<String> {
        s.split("::")
            .map(|p| {
                p.chars()
                    .take_while(|c| c.is_alphanumeric() || *c == '_')
                    .collect::<String>()
            })
            .take_while(|p| !p.is_empty())
            .collect()
    };
    let longest = |path: Vec<String>| -> Option<Vec<String>> {
        (1..=path.len())
            .rev()
            .map(|n| path[..n].to_vec())
            .find(|p| known.contains(p))
    };
    for (i, _) in code.match_indices("crate::") {
        if let Some(m) = longest(ident(&code[i + 7..])) {
            out.insert(m);
        }
    }
    let parent: Vec<String> = me[..me.len().saturating_sub(1)].to_vec();
    for (i, _) in code.match_indices("super::") {
        let rest = &code[i + 7..];
        let names: Vec<String> = if let Some(list) = rest.strip_prefix('{') {
            list.split('}')
                .next()
                .unwrap_or("")
                .split(',')
                .map(|n| n.trim().split("::").next().unwrap_or("").to_string())
                .collect()
        } else {
            vec![ident(rest).first().cloned().unwrap_or_default()]
        };
        for n in names {
            let mut p = parent.clone();
            p.push(n);
            out.insert(if known.contains(&p) {
                p
            } else {
                parent.clone()
            });
        }
    }
    out.remove(me);
    out
}

struct Tree {
    /// Module → the modules it names.
    deps: BTreeMap<Vec<String>, BTreeSet<Vec<String>>>,
    /// Module → lines of code (tests apart), path.
    sizes: Vec<(PathBuf, usize)>,
}

fn tree() -> Tree {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let src = root.join("src");
    let mut fs = Vec::new();
    files(&src, &mut fs);
    fs.sort();
    let known: BTreeSet<Vec<String>> = fs.iter().map(|f| module_of(&src, f)).collect();
    let mut deps = BTreeMap::new();
    let mut sizes = Vec::new();
    for f in &fs {
        let text = std::fs::read_to_string(f).unwrap();
        let c = code(&text);
        let me = module_of(&src, f);
        sizes.push((
            f.strip_prefix(&root).unwrap().to_path_buf(),
            text.split("\n#[cfg(test)]")
                .next()
                .unwrap_or("")
                .lines()
                .count(),
        ));
        if me.is_empty() || me.first().is_some_and(|m| m == "test_support") {
            continue;
        }
        deps.insert(me.clone(), references(&c, &me, &known));
    }
    Tree { deps, sizes }
}

/// Top-level module → the top-level modules it imports.
fn top_level(t: &Tree) -> BTreeMap<String, BTreeSet<String>> {
    let mut top: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for (m, ds) in &t.deps {
        let e = top.entry(m[0].clone()).or_default();
        for d in ds {
            if d[0] != m[0] && d[0] != "test_support" {
                e.insert(d[0].clone());
            }
        }
    }
    top
}

/// The table docs/architecture.md carries.
fn table(top: &BTreeMap<String, BTreeSet<String>>) -> String {
    let mut s = String::from("| module | imports |\n|---|---|\n");
    for m in LAYERS {
        let ds: Vec<String> = LAYERS
            .iter()
            .filter(|d| top.get(*m).is_some_and(|x| x.contains(**d)))
            .map(|d| format!("`{d}`"))
            .collect();
        s.push_str(&format!(
            "| `{m}` | {} |\n",
            if ds.is_empty() {
                "–".to_string()
            } else {
                ds.join(", ")
            }
        ));
    }
    s
}

#[test]
fn no_module_imports_one_above_it() {
    let t = tree();
    let top = top_level(&t);
    for m in top.keys() {
        assert!(
            LAYERS.contains(&m.as_str()),
            "a top-level module {m} not in LAYERS"
        );
    }
    for (m, ds) in &top {
        let lm = LAYERS.iter().position(|l| l == m).unwrap();
        for d in ds {
            let ld = LAYERS.iter().position(|l| l == d).unwrap();
            assert!(ld < lm, "{m} imports {d}, which is above it");
        }
    }
}

#[test]
fn no_two_modules_of_a_folder_import_each_other() {
    let t = tree();
    for (a, ds) in &t.deps {
        for b in ds {
            let siblings = a.len() == b.len() && a[..a.len() - 1] == b[..b.len() - 1];
            if siblings && t.deps.get(b).is_some_and(|x| x.contains(a)) {
                panic!("{} and {} import each other", a.join("::"), b.join("::"));
            }
        }
    }
}

#[test]
fn no_source_file_is_longer_than_its_job() {
    for (path, lines) in tree().sizes {
        let p = path.to_string_lossy();
        if lines > MAX_LINES {
            assert!(
                LONG.iter().any(|(f, _)| *f == p),
                "{p}: {lines} lines of code, more than {MAX_LINES}: split it by job, or say in \
                 LONG why its one job takes them"
            );
        }
    }
}

#[test]
fn docs_architecture_draws_these_imports() {
    let t = tree();
    let want = table(&top_level(&t));
    let doc = std::fs::read_to_string(
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("docs/architecture.md"),
    )
    .unwrap();
    let have = doc
        .split("<!-- imports -->")
        .nth(1)
        .unwrap_or("")
        .trim_start_matches('\n');
    assert!(
        have.starts_with(&want),
        "docs/architecture.md's import table is not the tree's; it is:\n\n{want}"
    );
}
