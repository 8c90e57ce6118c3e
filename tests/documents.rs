//! The tracked documents speak of the product: no file a user reads (README, docs, scripts,
//! profiles, sources, tests) tells how or when the work on it was done, or holds an
//! absolute path of one machine. History belongs in CHANGELOG.md, which is not checked.

use std::path::{Path, PathBuf};

/// Lower-case phrases that tell the work's history rather than the product.
const HISTORY: &[&str] = &[
    "session",
    "not yet run",
    "not run yet",
    "not yet measured",
    "not measured yet",
    "earlier probe",
];

/// The top folders of absolute paths that belong to one machine (`/<name>/`, put together
/// at run time so that this file names no such path either).
const MACHINE_DIRS: &[&str] = &["work", "root", "home"];

/// The folders and files checked, from the repository root.
const ROOTS: &[&str] = &[
    "README.md",
    "docs",
    "scripts",
    "profiles",
    "src",
    "tests",
    "cuda",
    "ipc",
    ".ci",
    "build.rs",
    "Cargo.toml",
];

/// Text files by extension; binaries and measured data (SVG, PNG, CSV) are left out, the
/// JSON reports of docs/ included (a run's metrics name its profile, not a path).
fn is_text(p: &Path) -> bool {
    matches!(
        p.extension().and_then(|e| e.to_str()),
        Some("md" | "rs" | "sh" | "py" | "c" | "h" | "cu" | "json" | "toml" | "patch")
    ) || p.file_name().is_some_and(|n| n == "run")
}

fn walk(p: &Path, out: &mut Vec<PathBuf>) {
    if p.is_dir() {
        let Ok(rd) = std::fs::read_dir(p) else { return };
        let mut v: Vec<_> = rd.flatten().map(|e| e.path()).collect();
        v.sort();
        for q in v {
            walk(&q, out);
        }
    } else if is_text(p) {
        out.push(p.to_path_buf());
    }
}

#[test]
fn the_documents_tell_no_history_and_no_machine_paths() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let me = root.join("tests/documents.rs");
    let mut files = Vec::new();
    for r in ROOTS {
        walk(&root.join(r), &mut files);
    }
    assert!(files.len() > 50, "only {} files found", files.len());
    let machine_paths: Vec<String> = MACHINE_DIRS.iter().map(|d| format!("/{d}/")).collect();
    let words: Vec<&str> = HISTORY
        .iter()
        .copied()
        .chain(machine_paths.iter().map(String::as_str))
        .collect();
    let mut found = Vec::new();
    for f in files.iter().filter(|f| **f != me) {
        let Ok(text) = std::fs::read_to_string(f) else {
            continue;
        };
        for (i, line) in text.lines().enumerate() {
            let low = line.to_lowercase();
            for w in &words {
                if low.contains(w) {
                    let rel = f.strip_prefix(root).unwrap_or(f);
                    found.push(format!(
                        "{}:{}: {:?} in {}",
                        rel.display(),
                        i + 1,
                        w,
                        line.trim()
                    ));
                }
            }
        }
    }
    assert!(
        found.is_empty(),
        "history or machine paths:\n{}",
        found.join("\n")
    );
}

/// Every repository path a document names in backticks (`docs/…`, `scripts/…`, …) is there,
/// relative to the root or to the document.
#[test]
fn the_paths_the_documents_name_exist() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut docs = vec![root.join("README.md")];
    walk(&root.join("docs"), &mut docs);
    docs.retain(|d| d.extension().is_some_and(|e| e == "md"));
    let prefixes = [
        "docs/",
        "scripts/",
        "profiles/",
        "tests/",
        "src/",
        "cuda/",
        "reference/",
        "ipc/",
    ];
    let mut missing = Vec::new();
    for d in &docs {
        let text = std::fs::read_to_string(d).unwrap();
        // The text between pairs of backticks: every second piece.
        for quoted in text.split('`').skip(1).step_by(2) {
            let Some(first) = quoted.split_whitespace().next() else {
                continue;
            };
            let path = first.trim_end_matches(['.', ',', ';', ':', ')']);
            if !prefixes.iter().any(|p| path.starts_with(p))
                || path.contains(['{', '*', '…', '<', '$'])
            {
                continue;
            }
            let here = d.parent().unwrap().join(path);
            if !root.join(path).exists() && !here.exists() {
                let rel = d.strip_prefix(root).unwrap_or(d);
                missing.push(format!("{}: {path}", rel.display()));
            }
        }
    }
    assert!(
        missing.is_empty(),
        "named but missing:\n{}",
        missing.join("\n")
    );
}
