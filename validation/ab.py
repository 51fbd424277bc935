#!/usr/bin/env python3
"""A/B timing of two rbcflow binaries, alternating, on the IB scenes.

    git worktree add /tmp/old OLD_COMMIT && (cd /tmp/old && cargo build --release)
    cargo build --release
    python3 validation/ab.py /tmp/old/target/release/rbcflow target/release/rbcflow [--rounds 3]

On a shared machine the speed drifts over minutes, so one binary's figure against another's
taken at another time says little; this runs them alternately, round after round:
- `rbcflow bench --only hct32_asym --threads 2` (80 cells, Hct 32 %; `--threads N` to
  change): the f64 step time and its IB part (ib_fraction times the step);
- `rbcflow run cases/paper/sym_s0.7_h5.ron --until 2e-4 --threads 1` (8 cells, one thread):
  the wall time (`--no-run8` leaves it out).
Prints one line per measurement and the medians. Run it on an otherwise idle machine.
"""
import argparse
import json
import os
import shutil
import statistics
import subprocess
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)


def bench(exe, threads):
    out = subprocess.run([exe, "bench", "--only", "hct32_asym", "--threads", str(threads), "--json"],
                         check=True, capture_output=True, text=True).stdout
    r = [r for r in json.loads(out) if r["precision"] == "f64"][0]
    step = r["seconds"] / r["steps"]
    return step * 1e3, step * r["ib_fraction"] * 1e3


def run8(exe):
    d = tempfile.mkdtemp(prefix="rbcflow_ab_")
    t0 = time.perf_counter()
    subprocess.run([exe, "run", os.path.join(ROOT, "cases", "paper", "sym_s0.7_h5.ron"), "--out",
                    d, "--force", "--quiet", "--until", "2e-4", "--threads", "1"], check=True,
                   capture_output=True)
    t = time.perf_counter() - t0
    shutil.rmtree(d, ignore_errors=True)
    return t


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("old")
    ap.add_argument("new")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--threads", type=int, default=2, help="threads for the bench scene")
    ap.add_argument("--no-run8", action="store_true", help="time the bench scene only")
    a = ap.parse_args()
    res = {k: {"step": [], "ib": [], "run8": []} for k in ("old", "new")}
    for i in range(a.rounds):
        for k in ("old", "new"):
            step, ib = bench(getattr(a, k), a.threads)
            res[k]["step"].append(step)
            res[k]["ib"].append(ib)
            print(f"round {i + 1} {k}: hct32_asym f64, {a.threads} threads: step {step:.4f} ms, "
                  f"IB {ib:.4f} ms", flush=True)
    for i in range(0 if a.no_run8 else a.rounds):
        for k in ("old", "new"):
            t = run8(getattr(a, k))
            res[k]["run8"].append(t)
            print(f"round {i + 1} {k}: sym_s0.7_h5 to 2e-4 s, 1 thread: {t:.2f} s", flush=True)
    for what, unit in (("step", "ms"), ("ib", "ms")) + ((("run8", "s"),) if not a.no_run8 else ()):
        o, n = statistics.median(res["old"][what]), statistics.median(res["new"][what])
        print(f"median {what}: old {o:.4f} {unit}, new {n:.4f} {unit}, new/old {n / o:.3f}")


if __name__ == "__main__":
    main()
