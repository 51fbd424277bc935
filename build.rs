//! Build script: embeds `RBCFLOW_SOURCE_DIGEST`, an FNV-1a 64 hash of everything the binary is
//! built from: src/, assets/, Cargo.toml, Cargo.lock, this file, and every file that src/ pulls
//! in with `include_str!` or `include_bytes!` (the case files the benchmarks and tests read),
//! except the study tables under validation/ (see below). Two builds with the same digest come from the same source
//! and dependency versions, on any machine; `rbcflow sweep` reuses a completed point only when
//! the build that ran it had the same digest.

use std::path::{Path, PathBuf};

#[path = "src/fnv.rs"]
mod fnv;

/// Regular files under `dir`, recursively; hidden entries (editor swap files, `.DS_Store`)
/// and symbolic links are skipped.
fn files_under(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        if e.file_name().to_string_lossy().starts_with('.') {
            continue;
        }
        match e.file_type() {
            Ok(t) if t.is_dir() => files_under(&e.path(), out),
            Ok(t) if t.is_file() => out.push(e.path()),
            _ => {}
        }
    }
}

/// The files a Rust source names in `include_str!("...")` / `include_bytes!("...")`, resolved
/// against its directory as the compiler does.
fn includes(rs: &Path, out: &mut Vec<PathBuf>) {
    let Ok(text) = std::fs::read_to_string(rs) else {
        return;
    };
    for mac in ["include_str!(\"", "include_bytes!(\""] {
        for (at, _) in text.match_indices(mac) {
            let rest = &text[at + mac.len()..];
            if let Some(end) = rest.find('"') {
                let dir = rs.parent().expect("a file has a directory");
                out.push(dir.join(&rest[..end]));
            }
        }
    }
}

fn main() {
    let root = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").expect("set by cargo"));
    let mut files = vec![
        root.join("Cargo.toml"),
        root.join("Cargo.lock"),
        root.join("build.rs"),
    ];
    for d in ["src", "assets"] {
        files_under(&root.join(d), &mut files);
        println!("cargo:rerun-if-changed={d}");
    }
    let sources: Vec<PathBuf> = files
        .iter()
        .filter(|p| p.extension().is_some_and(|e| e == "rs"))
        .cloned()
        .collect();
    let mut included = Vec::new();
    for rs in &sources {
        includes(rs, &mut included);
    }
    // The study tables that `rbcflow info` embeds (validation/pareto.csv, lbm_vs_fem.csv) are
    // left out: they change only the text of its accuracy estimate, never a run's result, and
    // `report.py --full` rewrites them (their wall times), so hashing them would give every
    // build after a full report a new digest and make the next `--full` start over.
    let tables = root.join("validation");
    let tables = tables.canonicalize().unwrap_or(tables);
    included.retain(|p| !p.canonicalize().unwrap_or(p.clone()).starts_with(&tables));
    for p in &included {
        println!("cargo:rerun-if-changed={}", p.display());
    }
    files.extend(included);
    for f in ["Cargo.toml", "Cargo.lock", "build.rs"] {
        println!("cargo:rerun-if-changed={f}");
    }
    // Relative, normalised paths with '/' separators, sorted and without repeats: the digest
    // does not depend on where the checkout lives, on the order the file system lists it, or
    // on how many sources include the same file.
    let mut named: Vec<(String, PathBuf)> = files
        .into_iter()
        .map(|p| {
            let p = p.canonicalize().unwrap_or(p);
            let base = root.canonicalize().unwrap_or(root.clone());
            let rel = p.strip_prefix(&base).unwrap_or(&p).to_string_lossy();
            (rel.replace('\\', "/"), p)
        })
        .collect();
    named.sort();
    named.dedup_by(|a, b| a.0 == b.0);
    let mut h = fnv::Fnv64::default();
    for (rel, p) in &named {
        // A missing file (Cargo.lock in a fresh checkout of a library) hashes as empty.
        let body = std::fs::read(p).unwrap_or_default();
        h.bytes(rel.as_bytes());
        h.bytes(&[0]);
        h.bytes(&(body.len() as u64).to_le_bytes());
        h.bytes(&body);
    }
    println!("cargo:rustc-env=RBCFLOW_SOURCE_DIGEST={:016x}", h.finish());
}
