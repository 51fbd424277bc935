#!/usr/bin/env python3
"""Write validation/REPORT.md: speed (rbcflow against lbmpy, side by side), the roofline
fraction, the IB share, and pointers to the physics validations.

    cargo build --release
    python3 validation/report.py --full    # every study below, then --run: the whole report
    python3 validation/report.py --run     # runs both benchmarks back to back, then writes
    python3 validation/report.py           # rewrites REPORT.md from the saved files

`--full` first runs, one after the other (about seven hours on two cores; the cell studies
run at the shipped settings, dx = 0.25 um and tau = 3, and reuse each other's runs where they
are the same run: see validation/common.py):
    python3 validation/shapes.py
    python3 validation/fluid_convergence.py
    python3 validation/lbm_vs_fem.py --fine
    python3 validation/corner_order.py
    python3 validation/pareto.py
    python3 validation/stability.py
    python3 validation/paper_tables.py
    python3 validation/paper_tables.py --exact
    python3 validation/hematocrit.py
    python3 validation/figures.py
    python3 validation/transit.py
    python3 validation/ensembles.py
    python3 validation/paper_tables.py --dx 0.125e-6 --only sym_s0.7_h2.5,sym_s0.9_h2.5
    python3 validation/paper_tables.py --tau 1
    python3 validation/paper_tables.py --tau 2
    python3 validation/cell_time_step.py
    python3 validation/depth.py
    python3 validation/stretch.py
    python3 validation/end_to_end.py
    python3 validation/phase_separation.py
    python3 validation/capsule.py
    python3 validation/ib_cost.py

`--full` records each finished step in out/report_full.json with the source digest of the
binary (`rbcflow --version`) and a digest of the step's inputs (its script, cases/, and the
`--against` tables). Run again after an interruption, it skips the steps finished by the
same build with the same inputs; the interrupted study starts over, though the studies that
run through `rbcflow sweep` (ensembles, lbm_vs_fem, corner_order, pareto, hematocrit,
transit) skip the points that build finished. A
rebuild from changed source starts over. `--fresh` runs every step again, but the sweeps
still reuse that build's finished points (delete out/ to redo those too). The steps run a
copy of the binary (out/report_full_rbcflow, through $RBCFLOW, which every script here
honours), so a rebuild during the run does not reach them. When every step is of one build
and its inputs are unchanged, the report says so under its commit line.

`--run` executes, on the same machine, the STREAM triad (validation/stream_triad.c), then
`--rounds N` (default 5) alternating rounds of
    ./target/release/rbcflow bench --json --threads 2
    python3 validation/lbmpy_bench.py --reps 5 --json ...
(the second only when lbmpy imports; see validation/lbmpy_bench.py for its scenarios), and saves
the median round of each scene, with every round's figure, in validation/bench.json and
validation/lbmpy_bench.json. Ratios are medians of the per-round ratios.
"""
import argparse
import csv
import datetime
import json
import math
import os
import platform
import re
import shutil
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)

# STREAM triad on this machine class as issue 4 quotes it (real traffic, 2 threads); replaced
# by the measurement of validation/stream_triad.c (stream.json) when one was made.
STREAM_GB_S_2T = 46.0
Q = 9


def stream_gb_s():
    """Real memory traffic of a 2-thread triad (GB/s) and where the figure comes from."""
    st = load("stream.json")
    if st:
        # STREAM counts 3 arrays; the write-allocate read of the destination is real traffic too.
        return st["triad_gb_s"] * 4.0 / 3.0, (
            f"measured in the same run by validation/stream_triad.c: triad {st['triad_gb_s']:.1f} "
            f"GB/s as STREAM counts it, {st['triad_gb_s'] * 4 / 3:.1f} GB/s of real traffic with "
            "the write-allocate read")
    return STREAM_GB_S_2T, "issue 4's figure for this machine class (not measured here)"


def roofline_mlups(bytes_per_pop, in_place):
    """MLUPS at the memory roofline: reading and writing 9 populations per node, plus the
    write-allocate read of the destination for a two-grid scheme."""
    passes = 2 if in_place else 3
    return stream_gb_s()[0] * 1e9 / (passes * Q * bytes_per_pop) / 1e6


def run_stream():
    """Compile and run the triad (2 threads) into stream.json, where gcc is available."""
    import tempfile
    if not shutil.which("gcc"):
        return
    with tempfile.TemporaryDirectory() as d:
        exe = os.path.join(d, "stream_triad")
        r = subprocess.run(["gcc", "-O3", "-fopenmp", os.path.join(HERE, "stream_triad.c"), "-o",
                            exe])
        if r.returncode != 0:
            return
        out = subprocess.run([exe], capture_output=True, text=True, check=True,
                             env={**os.environ, "OMP_NUM_THREADS": "2"}).stdout
        open(os.path.join(HERE, "stream.json"), "w").write(out)


def median_record(records, key):
    """The record whose `key` is the median of `records` (the lower middle for an even count),
    with every round's value of `key` added as `rounds_<key>`."""
    order = sorted(records, key=lambda r: r[key])
    mid = dict(order[(len(order) - 1) // 2])
    mid["rounds_" + key] = [r[key] for r in records]
    return mid


def run_benchmarks(rounds):
    """`rounds` rounds of rbcflow bench then lbmpy_bench, alternating, so that each pair of
    figures is measured minutes apart at most; the saved figures are the median rounds."""
    exe = os.environ.get("RBCFLOW", EXE)
    if not os.path.exists(exe):
        sys.exit("build first: cargo build --release")
    run_stream()
    ours, theirs = [], []
    tmp = os.path.join(HERE, "lbmpy_bench.round.json")
    for k in range(rounds):
        print(f"benchmark round {k + 1} of {rounds}", file=sys.stderr)
        out = subprocess.run([exe, "bench", "--json", "--threads", "2"], capture_output=True,
                             text=True, check=True).stdout
        ours.append(json.loads(out))
        r = subprocess.run([sys.executable, os.path.join(HERE, "lbmpy_bench.py"), "--reps", "5",
                            "--json", tmp])
        if r.returncode == 0 and os.path.exists(tmp):
            theirs.append(json.load(open(tmp)))
            os.remove(tmp)
    keyed = lambda rec: (rec["name"], rec["precision"])
    merged = [median_record([[x for x in rnd if keyed(x) == keyed(rec)][0] for rnd in ours],
                            "mlups") for rec in ours[0]]
    open(os.path.join(HERE, "bench.json"), "w").write(json.dumps(merged, indent=2) + "\n")
    if len(theirs) == rounds:
        merged = [median_record([[x for x in rnd if keyed(x) == keyed(rec)][0] for rnd in theirs],
                                "mlups_median") for rec in theirs[0]]
        open(os.path.join(HERE, "lbmpy_bench.json"), "w").write(json.dumps(merged, indent=2) + "\n")
    else:
        print("lbmpy benchmark failed; REPORT.md keeps the rbcflow side only", file=sys.stderr)
    rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                         cwd=ROOT).stdout.strip()
    version = subprocess.run([exe, "--version"], capture_output=True, text=True,
                             check=True).stdout.strip()
    meta = {"commit": rev, "binary": version, "date": datetime.date.today().isoformat(),
            "rounds": rounds}
    open(os.path.join(HERE, "bench_meta.json"), "w").write(json.dumps(meta) + "\n")


STUDIES = [
    ["shapes.py"],
    ["fluid_convergence.py"],
    ["lbm_vs_fem.py", "--fine"],
    ["corner_order.py"],
    ["pareto.py"],
    ["stability.py"],
    ["paper_tables.py"],
    ["paper_tables.py", "--exact"],
    ["hematocrit.py"],
    ["figures.py"],
    ["transit.py"],
    ["ensembles.py"],
    # The two all-or-nothing entries the shipped lattice misses, on a lattice twice as fine.
    ["paper_tables.py", "--dx", "0.125e-6", "--only", "sym_s0.7_h2.5,sym_s0.9_h2.5"],
    # The time-step trade: the same tables at smaller steps (cell_time_step.py tabulates them).
    ["paper_tables.py", "--tau", "1"],
    ["paper_tables.py", "--tau", "2"],
    ["cell_time_step.py"],
    ["depth.py"],
    ["stretch.py"],
    ["end_to_end.py"],
    ["phase_separation.py"],
    ["capsule.py"],
    ["ib_cost.py"],
]


EXE = os.environ.get("RBCFLOW", os.path.join(ROOT, "target", "release", "rbcflow"))
# What `--full` has finished, so that an interrupted `--full` resumes (not under validation/:
# it describes this checkout's runs, not the committed results).
PROGRESS = os.path.join(ROOT, "out", "report_full.json")


def source_digest(exe=EXE):
    """The source digest of an rbcflow binary (`rbcflow --version`; see build.rs)."""
    out = subprocess.run([exe, "--version"], capture_output=True, text=True, check=True).stdout
    m = re.search(r"\(source ([0-9a-f]+)\)", out)
    if not m:
        sys.exit(f"cannot read the source digest from `{exe} --version`: {out!r}")
    return m.group(1)


def step_digest(step):
    """What a step of `--full` depends on besides the binary: its script, every case file
    under cases/ (the studies edit copies of them), and any file named among its arguments
    (the `--against` tables of earlier steps). A change reruns the step."""
    import hashlib
    h = hashlib.sha256()
    files = [os.path.join(HERE, step[0])]
    for d, _, names in sorted(os.walk(os.path.join(ROOT, "cases"))):
        files += [os.path.join(d, n) for n in sorted(names)]
    files += [os.path.join(ROOT, x) for x in step[1:] if os.path.isfile(os.path.join(ROOT, x))]
    for f in files:
        h.update(os.path.relpath(f, ROOT).encode() + b"\0")
        h.update(open(f, "rb").read())
    return h.hexdigest()[:16]


BENCH_STEP = ["report.py", "--run"]


def steps():
    """Every step of `--full`, in order: the studies, then the benchmarks."""
    return STUDIES + [BENCH_STEP]


def load_progress(src, fresh):
    """The record of finished steps, if it is of this build (`src`) and `fresh` is not set."""
    p = load_json(PROGRESS)
    if fresh or not p or p.get("source_digest") != src:
        return {"source_digest": src, "started": now(), "done": {}}
    return p


def is_done(prog, step):
    return prog["done"].get(" ".join(step), {}).get("inputs") == step_digest(step)


def mark_done(prog, step):
    prog["done"][" ".join(step)] = {"inputs": step_digest(step), "finished": now()}
    os.makedirs(os.path.dirname(PROGRESS), exist_ok=True)
    tmp = PROGRESS + ".tmp"
    json.dump(prog, open(tmp, "w"), indent=1)
    os.replace(tmp, PROGRESS)


def now():
    return datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")


def run_full(src, fresh, rounds):
    """Every study in order, then the benchmarks, skipping the steps that `--full` already
    finished with this build (`src`) and the same inputs (step_digest)."""
    prog = load_progress(src, fresh)
    # The steps run a copy of the binary, so that a rebuild while the hours of runs go on
    # cannot mix two builds into one report. Copied whole, then renamed into place.
    frozen = os.path.join(os.path.dirname(PROGRESS), "report_full_rbcflow")
    if not os.path.exists(frozen) or source_digest(frozen) != src:
        os.makedirs(os.path.dirname(frozen), exist_ok=True)
        shutil.copy2(EXE, frozen + ".tmp")
        os.replace(frozen + ".tmp", frozen)
    os.environ["RBCFLOW"] = frozen
    for st in steps():
        key = " ".join(st)
        if is_done(prog, st):
            print("== done already:", key, file=sys.stderr, flush=True)
            continue
        print("==", key, file=sys.stderr, flush=True)
        if st is BENCH_STEP:
            run_benchmarks(rounds)
        else:
            subprocess.run([sys.executable, os.path.join(HERE, st[0]), *st[1:]], check=True,
                           cwd=ROOT)
        mark_done(prog, st)


def full_record():
    """A line saying that every study of `--full` (and its benchmarks, where they are the ones
    saved) ran from one build with the inputs as they are now, or None."""
    p = load_json(PROGRESS)
    if not p or not all(is_done(p, st) for st in STUDIES):
        return None
    meta = load("bench_meta.json") or {}
    m = re.search(r"\(source ([0-9a-f]+)\)", meta.get("binary", ""))
    bench_same = is_done(p, BENCH_STEP) and m is not None and m.group(1) == p["source_digest"]
    done = [v["finished"] for k, v in p["done"].items()
            if bench_same or k != " ".join(BENCH_STEP)]
    what = "Every study and the benchmarks" if bench_same else "Every study"
    line = (f"{what} ran by `report.py --full` from one build (rbcflow source digest "
            f"{p['source_digest']}, from `rbcflow --version`), started {p['started']}, last "
            f"step finished {max(done)}.")
    if not bench_same:
        line += (" The benchmarks were run again since, by `report.py --run` and the build their "
                 "section names.")
    return line


def embed(name, title, sections=None):
    """The body of validation/NAME (its first heading dropped) under TITLE, or only its
    `## ` sections whose titles start with one of `sections`."""
    p = os.path.join(HERE, name)
    if not os.path.exists(p):
        return [f"## {title}", "", f"({name} has not been generated yet.)", ""]
    lines = open(p).read().rstrip("\n").split("\n")
    if lines and lines[0].startswith("# "):
        lines = lines[1:]
    if sections:
        keep, out = False, []
        for l in lines:
            if l.startswith("## "):
                keep = any(l[3:].startswith(s) for s in sections)
                l = "#" + l  # one level down
            elif l.startswith("Generated by"):
                out.append(l)
                continue
            if keep:
                out.append(l)
        lines = out
    else:
        lines = ["#" + l if l.startswith("## ") else l for l in lines]
    return [f"## {title}", "", f"From [{name}]({name}).", ""] + lines + [""]


def grid_study():
    """' (flow ratio A / B / C at dx = ..., order P)' from fluid_convergence.csv (asymmetric,
    TRT), or '' when it is missing."""
    from fluid_convergence import order
    p = os.path.join(HERE, "fluid_convergence.csv")
    if not os.path.exists(p):
        return ""
    rows = sorted((r for r in csv.DictReader(open(p))
                   if r["geometry"] == "asymmetric" and r["collision"] == "trt"),
                  key=lambda r: -float(r["dx_um"]))
    if len(rows) != 3:
        return ""
    a, b, c = (float(r["ratio_parent_upper"]) for r in rows)
    p_obs = order(a, b, c)
    p_obs = "" if math.isnan(p_obs) else f", order {p_obs:.2f}"
    return (" (TRT, flow ratio " + " / ".join(f"{x:.4f}" for x in (a, b, c)) + " at dx = "
            + " / ".join(f"{float(r['dx_um']):g}" for r in rows) + f" um{p_obs})")


def cpu_name():
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return "unknown CPU"


def load(name):
    return load_json(os.path.join(HERE, name))


def load_json(path):
    return json.load(open(path)) if os.path.exists(path) else None


def ratio(r, o):
    """rbcflow / lbmpy: the median of the per-round ratios when both files hold the same
    rounds (each pair measured minutes apart), else the ratio of the saved medians; and the
    per-round range as text."""
    a, b = r.get("rounds_mlups"), o.get("rounds_mlups_median")
    if a and b and len(a) == len(b):
        per = sorted(x / y for x, y in zip(a, b))
        return per[(len(per) - 1) // 2], f"{per[0]:.2f}-{per[-1]:.2f}"
    return r["mlups"] / o["mlups_median"], ""


def fmt(x, d=1):
    return "-" if x is None else f"{x:.{d}f}"


def one_step_verdict(single):
    """What the one-step-per-sweep ratios ("f64 0.96", ...) say about the bar."""
    short = [x.split()[0] for x in single if float(x.split()[1]) < 1.0]
    if not short:
        return ": the kernel alone meets it too."
    if len(short) == len(single):
        return ": without fusing steps, which lbmpy's kernels do not do, it is not met."
    return (f": without fusing steps, which lbmpy's kernels do not do, it is not met in "
            f"{' or '.join(short)}.")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--run", action="store_true", help="run both benchmarks first")
    ap.add_argument("--rounds", type=int, default=5,
                    help="alternating rounds of the two benchmarks (--run; default 5)")
    ap.add_argument("--full", action="store_true",
                    help="run every study, then the benchmarks; resumes an interrupted --full of "
                         "the same build")
    ap.add_argument("--fresh", action="store_true",
                    help="with --full: run every step again, even those already finished")
    a = ap.parse_args()
    if a.full:
        if not os.path.exists(EXE):
            sys.exit("build first: cargo build --release")
        run_full(source_digest(), a.fresh, a.rounds)
    elif a.run:
        run_benchmarks(a.rounds)
    ours = load("bench.json") or []
    theirs = load("lbmpy_bench.json") or []
    rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                         text=True, cwd=HERE).stdout.strip()
    L = ["# rbcflow validation report", "",
         "Regenerated as a whole by `cargo build --release && python3 validation/report.py "
         "--full` (every study, then the benchmarks); `python3 validation/report.py --run` reruns "
         "only the benchmarks, and `python3 validation/report.py` only reassembles this file from "
         "the saved results. Each section names the command that produced it.", "",
         f"Commit {rev}; {cpu_name()}, {os.cpu_count()} cores, {platform.system()}.", "",
         *([rec, ""] if (rec := full_record()) else []),
         "## Physics", "",
         "- Poiseuille flow, BGK slip and second-order convergence, mass conservation, the symmetric "
         "flux split and the asymmetric flow ratio: `cargo test --release` (tests/poiseuille.rs, "
         "tests/conservation.rs, tests/bifurcation.rs).",
         f"- Grid study of the asymmetric bifurcation{grid_study()}: "
         "[fluid_convergence.md](fluid_convergence.md), from "
         "`python3 validation/fluid_convergence.py`.",
         "- LBM against the finite-element Navier-Stokes reference (below, and "
         "[lbm_vs_fem.md](lbm_vs_fem.md)), from `python3 validation/lbm_vs_fem.py --fine`; the FEM "
         "solution itself and its mesh convergence: [ns_reference/](ns_reference/README.md).",
         "- The cells, at the shipped settings (dx = 0.25 um, TRT, tau = 3; the paper's "
         "k_l = k_b read as energies of a 1 cm slab): Tables 2 and 3, every entry as an "
         "8-member ensemble, the Figs. 5 and 9 studies and the snapshot figures, below; the "
         "time step's stability map and trade, the depth (stiffness-scale) study and the "
         "stretch guard after them.", "",
         ]
    fem_md = os.path.join(HERE, "lbm_vs_fem.md")
    if os.path.exists(fem_md):
        body = open(fem_md).read().split("\n", 1)[1]
        L += ["## LBM against Navier-Stokes", ""] + body.strip().split("\n") + [""]
    L += embed("corner_order.md", "The order of convergence at fine dx")
    L += embed("shapes.md", "Equilibrium shapes")
    L += embed("paper_tables.md", "Tables 2 and 3 at the shipped settings")
    L += embed("paper_tables_exact.md", "Tables 2 and 3 from the exact start (no shift)")
    L += embed("ensembles.md", "Every Table 2-3 entry as a distribution")
    L += embed("paper_tables_dx0.125.md",
               "The two all-or-nothing misses on a finer lattice (dx = 0.125 um)")
    L += embed("transit.md", "Fig. 5: transit velocity against stiffness")
    L += embed("hematocrit.md", "Fig. 9: cell-free layer and separation efficiency")
    L += embed("phase_separation.md",
               "Beyond the paper: the phase-separation law of 2D red cells (FQE against FQB)")
    L += embed("capsule.md", "The capsule in shear against an independent Stokes solution")
    L += embed("figures.md", "The paper's snapshot figures")
    L += embed("cell_time_step.md", "The time step of the cell cases")
    L += embed("depth.md", "How much the stiffness reading matters (depth study)")
    L += embed("stretch.md", "The stretch guard")
    L += embed("pareto.md", "The speed/accuracy trade")
    L += embed("stability.md", "Stability at the extremes", sections=["Findings"])
    L += embed("ib_cost.md", "The cost of cells: IB wall time per membrane node and step")
    meta = load("bench_meta.json")
    when = ""
    if meta:
        # The binary says which source it was built from; the checkout may have moved on
        # (`--full` runs a frozen copy of the binary).
        built = f" by `{meta['binary']}`" if meta.get("binary") else ""
        when = (f"Benchmarks run{built} on {meta['date']} (checkout at commit {meta['commit']}), "
                f"{meta['rounds']} rounds. ")
    L += ["## Speed", "",
         when + "`rbcflow bench --json --threads 2`: in each round, the median of 5 repetitions of the "
         "listed steps after a warm-up of a quarter as many; the table shows each scene's median "
         "round. MLUPS counts every box node (lbmpy's convention); fluid MLUPS "
         "counts fluid nodes only (solid nodes are never visited). `ib_fraction` is the share of the "
         "step time spent in membrane and contact forces, spreading, interpolation and moving; the "
         "part of spreading that runs inside the lattice pass (each row's force summed from the "
         "cells' patches just before the row is updated) counts as its threads' time over their "
         "number.", "",
         "| scene | size | precision | threads | steps | median s | MLUPS | fluid MLUPS | ib_fraction "
         "| share of its kernel's roofline |",
         "|---|---|---|---|---|---|---|---|---|---|"]
    for r in ours:
        roof = ""
        if r["name"] in ("channel_2048", "channel_2048_onestep", "channel_2048_twogrid"):
            bpp = 8 if r["precision"] == "f64" else 4
            in_place = r["name"] != "channel_2048_twogrid"
            roof = f"{100 * r['mlups'] / roofline_mlups(bpp, in_place):.0f} %"
        L.append(f"| {r['name']} | {r['nx']}x{r['ny']} | {r['precision']} | {r['threads']} | "
                 f"{r['steps']} | {r['seconds']:.4f} | {r['mlups']:.1f} | {r['fluid_mlups']:.1f} | "
                 f"{r['ib_fraction']:.3f} | {roof} |")
    phased = [r for r in ours if r.get("ib_phases_ns_per_node")]
    if phased:
        names = [("membrane", "membrane forces"), ("contact", "contact (walls, cells)"),
                 ("stencils", "kernel stencils"), ("spread", "spreading onto patches"),
                 ("add_patches", "summing the patches into each row (in the lattice pass)"),
                 ("interpolate_move", "interpolating and moving")]
        threads = sorted({r["threads"] for r in phased})
        L += ["", "Where the IB share goes: `ib_phases_ns_per_node` of the scenes above (the same "
              "median rounds; each scene with cells runs one more repetition with the phases "
              "timed, after its timed ones). Nanoseconds per membrane node and step. Each "
              "phase adds up the threads' times "
              f"({' or '.join(map(str, threads))} threads here), so the column is not the IB "
              "share's wall time:", "",
              "| phase | " + " | ".join(f"{r['name']} {r['precision']}" for r in phased) + " |",
              "|---|" + "---|" * len(phased)]
        for key, label in names:
            L.append(f"| {label} | " + " | ".join(f"{r['ib_phases_ns_per_node'][key]:.1f}"
                                                  for r in phased) + " |")
    L += ["",
          f"Roofline: {stream_gb_s()[0]:.1f} GB/s of memory traffic with 2 threads "
          f"({stream_gb_s()[1]}). A two-grid kernel "
          "moves 3 x 9 populations per node (read, write, write-allocate): "
          f"{roofline_mlups(8, False):.0f} MLUPS in f64, {roofline_mlups(4, False):.0f} in f32. "
          "An in-place kernel (AA pattern) moves 2 x 9: "
          f"{roofline_mlups(8, True):.0f} and {roofline_mlups(4, True):.0f}. rbcflow streams in "
          "place (AA pattern) by default, and without cells it fuses four steps per sweep over the "
          "rows on a lattice over 16 MiB (two on a smaller one; docs/architecture.md), "
          "so `channel_2048` moves the populations once per four steps and its share of the "
          "one-step roofline can reach 400 %; `channel_2048_onestep` is the same scene one step "
          "per sweep, like lbmpy's kernels, and `channel_2048_twogrid` on its two-grid "
          "pull kernel, in the same run; `bifurcation_asym_bouzidi` and its `_twogrid` twin "
          "are the empty bifurcation with Bouzidi walls, in place and on two grids. "
          "`box_560x160` fits in cache and "
          "measures the arithmetic alone. An in-place kernel reads each cache line and writes it "
          "back while it is still in cache, so it can move more than a triad (whose destination "
          "lines must first be fetched) and its share can pass 100 %. This machine is shared: "
          "repeated runs of the same binary vary by up to 30 % over minutes, which is why the "
          "comparisons with lbmpy alternate: `report.py --run` runs rounds of `rbcflow bench` "
          "then `lbmpy_bench.py`, and the figures are the median rounds. The kernels ran "
          f"{ours[0].get('simd', 'avx2')} code (`rbcflow bench` prints the level; "
          "`RBCFLOW_SIMD=avx2` caps it).", ""]
    two = {r["precision"]: r for r in ours if r["name"] == "channel_2048_twogrid"}
    one = {r["precision"]: r for r in ours if r["name"] == "channel_2048_onestep"}
    fused = {r["precision"]: r for r in ours if r["name"] == "channel_2048"}
    for prec in ["f64", "f32"]:
        if prec in two and prec in one and prec in fused:
            L.append(f"- {prec}: in place / two-grid = {one[prec]['mlups'] / two[prec]['mlups']:.2f} "
                     "on the 2048^2 channel, one step per sweep; fusing steps gains "
                     f"{fused[prec]['mlups'] / one[prec]['mlups']:.2f} more.")
    by_name = {(r["name"], r["precision"]): r for r in ours}
    for prec in ["f64", "f32"]:
        hw = by_name.get(("bifurcation_asym", prec))
        bz = by_name.get(("bifurcation_asym_bouzidi", prec))
        bz2 = by_name.get(("bifurcation_asym_bouzidi_twogrid", prec))
        if hw and bz and bz2:
            L.append(f"- {prec}, empty bifurcation with Bouzidi walls: in place / two-grid = "
                     f"{bz['mlups'] / bz2['mlups']:.2f}; Bouzidi costs "
                     f"{hw['mlups'] / bz['mlups']:.2f} x half-way's time in place (each row sets its "
                     "interpolated wall links' incoming populations before its update).")
    L.append("")
    if theirs:
        by = {(r["name"], r["precision"]): r for r in theirs}
        ver = theirs[0].get("lbmpy_version", "?")
        L += ["## Side by side with lbmpy", "",
              f"lbmpy {ver} (generated, vectorised C with OpenMP, 2 threads), from "
              "`python3 validation/lbmpy_bench.py --reps 5 --json validation/lbmpy_bench.json`, run "
              "alternating with `rbcflow bench` by `report.py --run`. Each figure is the median round "
              f"of {len(ours[0].get('rounds_mlups', [1]))}, each round the median of 5 repetitions; "
              "the ratio is the median of the per-round ratios, so each ratio compares figures "
              "measured minutes apart.", "",
              "| scene | precision | rbcflow MLUPS | lbmpy variant | lbmpy MLUPS | rbcflow / lbmpy "
              "| per-round range |",
              "|---|---|---|---|---|---|---|"]
        pairs = [("channel_2048", "aa_2048", "in-place AA kernel, periodic box"),
                 ("channel_2048_onestep", "aa_2048", "in-place AA kernel, periodic box"),
                 ("channel_2048", "pull_2048", "two-grid pull kernel, periodic box"),
                 ("channel_2048", "channel_2048", "AA channel with walls and forcing"),
                 ("box_560x160", "box_560x160", "AA kernel at 560x160 (cache-resident)")]
        for prec in ["f64", "f32"]:
            for mine, other, what in pairs:
                r = next((x for x in ours if x["name"] == mine and x["precision"] == prec), None)
                o = by.get((other, prec))
                if r is None or o is None:
                    continue
                m = o.get("mlups_median")
                q, span = ratio(r, o)
                L.append(f"| {mine} | {prec} | {r['mlups']:.1f} | {what} | {fmt(m)} | "
                         f"{q:.2f} | {span} |")
        ratios = []
        for prec in ["f64", "f32"]:
            r = next((x for x in ours if x["name"] == "channel_2048" and x["precision"] == prec), None)
            o = by.get(("aa_2048", prec))
            if r and o:
                ratios.append(f"{prec} {ratio(r, o)[0]:.2f}")
        met = all(float(x.split()[1]) >= 1.0 for x in ratios) and ratios
        single = []
        for prec in ["f64", "f32"]:
            r = next((x for x in ours if x["name"] == "channel_2048_onestep"
                      and x["precision"] == prec), None)
            o = by.get(("aa_2048", prec))
            if r and o:
                single.append(f"{prec} {ratio(r, o)[0]:.2f}")
        L += ["", "The bar (issue 4) is rbcflow at least as fast as lbmpy's AA kernel at 2048^2 "
              f"(ratios {', '.join(ratios)}): " + ("met" if met else "not met; see \"What falls "
              "short\" below") + (f". One step per sweep, as lbmpy runs (`channel_2048_onestep`), "
              f"the ratios are {', '.join(single)}" + one_step_verdict(single)
              if single else "."), ""]
    else:
        L += ["## Side by side with lbmpy", "", "lbmpy was not available when this report was "
              "written (`pip install lbmpy==2.0 pystencils==2.0`, then `report.py --run`).", ""]
    L += embed("end_to_end.md", "End to end: the 18 Table 2-3 cases")
    short = []
    if theirs:
        by = {(r["name"], r["precision"]): r for r in theirs}
        for prec in ["f64", "f32"]:
            r = next((x for x in ours if x["name"] == "channel_2048" and x["precision"] == prec),
                     None)
            o = by.get(("aa_2048", prec))
            if r and o and ratio(r, o)[0] < 1.0:
                q, span = ratio(r, o)
                box = next((x for x in ours if x["name"] == "box_560x160"
                            and x["precision"] == prec), None)
                obox = by.get(("box_560x160", prec))
                boxq = f"{ratio(box, obox)[0]:.2f}" if box and obox else "?"
                short.append(f"- {prec}: rbcflow's in-place kernel runs the 2048^2 channel at "
                             f"{r['mlups']:.0f} MLUPS, lbmpy's AA kernel at "
                             f"{o['mlups_median']:.0f} (median per-round ratio {q:.2f}, "
                             f"range {span or '-'}). Both stream the same 144 (f64) or 72 "
                             "(f32) bytes per node; rbcflow's channel also pays for its Guo "
                             "forcing and walls, which lbmpy's periodic box does not have "
                             "(lbmpy's own channel with forcing is in the table above). At the "
                             f"cache-resident size the ratio is {boxq}: lbmpy's generated code "
                             "(common subexpressions eliminated, -Ofast) does fewer operations "
                             "per node than rbcflow's auto-vectorised loops, which keep IEEE "
                             "order so that every instruction set gives the same bits.")
    # The cost of cells (issue 4's ib_fraction <= 0.15 is withdrawn): at most 20 ns of wall
    # time per membrane node and step on 2 threads, measured by ib_cost.py.
    cost = load_json(os.path.join(HERE, "ib_cost.json"))
    if cost:
        two = cost["threads"]["2"]["ib_wall_ns_per_node_step"]
        if two > 20.0:
            shared = max(cost["meta"]["load_average_start"], cost["meta"]["load_average_end"])
            short.append(f"- The cells' cost for hct32_asym is {two:.1f} ns of wall time per "
                         "membrane node and step on 2 threads (target 20; "
                         f"[ib_cost.md](ib_cost.md), load average up to {shared:.1f} while it "
                         "ran). The floor while results stay bitwise what they were is about "
                         "40 ns of CPU time a node-step: the interpolation's gathers, the "
                         "fixed-order sums of spreading and the patch additions; below it needs "
                         "summation orders that change the last bits.")
    e2e = load("end_to_end.json")
    if e2e and e2e["wall_s"] > 600:
        short.append(f"- End to end, the 18 Table 2-3 cases took {e2e['wall_s']:.0f} s "
                     f"({e2e['wall_s'] / 60:.1f} min; target 10), see above.")
    L += ["## What falls short", ""] + short + [""]
    open(os.path.join(HERE, "REPORT.md"), "w").write("\n".join(L) + "\n")
    print("\n".join(L))


if __name__ == "__main__":
    main()
