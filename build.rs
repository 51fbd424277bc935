//! Build script: embeds `RBCFLOW_SOURCE_DIGEST`, an FNV-1a 64 hash of everything the binary is
//! built from (src/, assets/, Cargo.toml, Cargo.lock, this file). Two builds with the same
//! digest come from the same source and dependency versions, on any machine; `rbcflow sweep`
//! reuses a completed point only when the build that ran it had the same digest.

use std::path::{Path, PathBuf};

fn files_under(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() {
            files_under(&p, out);
        } else {
            out.push(p);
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
    for f in ["Cargo.toml", "Cargo.lock", "build.rs"] {
        println!("cargo:rerun-if-changed={f}");
    }
    // Relative paths with '/' separators, sorted: the digest does not depend on where the
    // checkout lives or on the order the file system lists it.
    let mut named: Vec<(String, PathBuf)> = files
        .into_iter()
        .map(|p| {
            let rel = p.strip_prefix(&root).unwrap_or(&p).to_string_lossy();
            (rel.replace('\\', "/"), p)
        })
        .collect();
    named.sort();
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |bytes: &[u8]| {
        for &b in bytes {
            h ^= b as u64;
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    };
    for (rel, p) in &named {
        // A missing file (Cargo.lock in a fresh checkout of a library) hashes as empty.
        let body = std::fs::read(p).unwrap_or_default();
        eat(rel.as_bytes());
        eat(&[0]);
        eat(&(body.len() as u64).to_le_bytes());
        eat(&body);
    }
    println!("cargo:rustc-env=RBCFLOW_SOURCE_DIGEST={h:016x}");
}
