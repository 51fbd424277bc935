"""What the cell studies share: the paper's tables, the shipped cases and their variants, and a
restartable pool of `rbcflow run` processes.

Only the standard library. A run's directory holds `cmd.json` (the command and the case text);
a later study that asks for the same command and case from the same build reuses the run
instead of repeating it, so an interrupted study picks up where it stopped.
"""
import csv
import json
import os
import re
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
EXE = os.environ.get("RBCFLOW", os.path.join(ROOT, "target", "release", "rbcflow"))
OUT = os.path.join(ROOT, "out", "studies")

GEOMS = ["sym", "asym"]
SHAPES = ["0.481", "0.7", "0.9"]
HOFFS = ["0", "2.5", "5"]
TABLE_CASES = [f"{g}_s{s}_h{h}" for g in GEOMS for s in SHAPES for h in HOFFS]
# The paper's three constants (Table 1, written N m) and the depth that converts them.
PAPER_ENERGIES_J = ["3.0e-13", "1.0e-12", "3.0e-12"]
PAPER_DEPTH_M = 1.0e-2
# The 11 entries of Tables 2-3 in which every cell takes one branch.
ALL_OR_NOTHING = [n for n in TABLE_CASES
                  if n.startswith("sym") and not n.endswith("_h0")
                  or n.startswith("asym") and n.endswith("_h0")
                  or n in ("asym_s0.481_h2.5", "asym_s0.9_h2.5")]


def need_binary():
    if not os.path.exists(EXE):
        sys.exit("build first: cargo build --release")


def source_digest():
    """The build's source digest (`rbcflow --version` prints it)."""
    out = subprocess.run([EXE, "--version"], capture_output=True, text=True).stdout
    m = re.search(r"source ([0-9a-f+]+)", out)
    return m.group(1) if m else out.strip()


def git_head():
    return subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                          text=True, cwd=ROOT).stdout.strip()


def paper_tables():
    """{case name: (first, second)} from validation/reference/paper_tables.csv."""
    rows = {}
    with open(os.path.join(HERE, "reference", "paper_tables.csv")) as f:
        for r in csv.DictReader(l for l in f if not l.startswith("#")):
            g = "sym" if r["geometry"] == "symmetric" else "asym"
            rows[f"{g}_s{r['reduced_area']}_h{r['h_off_um']}"] = (
                int(r["first_branch_count"]), int(r["second_branch_count"]))
    return rows


def shipped(name):
    return open(os.path.join(ROOT, "cases", "paper", name + ".ron")).read()


def replace_once(text, old, new):
    if old not in text:
        raise ValueError(f"not in the case: {old!r}")
    return text.replace(old, new, 1)


def variant(name, energy_j=None, depth_m=None, exact=False, transit=False, snapshots_ms=None,
            max_time_ms=None, seed=None):
    """The shipped case `name` with these changes, as text:
    energy_j / depth_m: the membrane's Slab(energy_j, depth_m) (every file);
    exact: no seeded shift of the starting positions (the paper's spots to the bit);
    seed: the seed of the shift (the shipped cases use 1);
    transit: stop once every cell has travelled one box length (AllCellsTransited);
    snapshots_ms: the snapshot times; max_time_ms: the stop rule's cap."""
    t = shipped(name)
    if energy_j is not None:
        t = re.sub(r"energy_j: [0-9.e+-]+", f"energy_j: {energy_j}", t)
    if depth_m is not None:
        t = re.sub(r"depth_m: [0-9.e+-]+", f"depth_m: {depth_m}", t)
    if exact:
        t = replace_once(t, "max_shift_m: 0.05e-6", "max_shift_m: 0.0")
    if seed is not None:
        t = replace_once(t, "perturb: (seed: 1,", f"perturb: (seed: {seed},")
    if transit:
        t = replace_once(t, "AllCellsPassed(", "AllCellsTransited(")
    if max_time_ms is not None:
        t = re.sub(r"max_time_s: [0-9.e+-]+", f"max_time_s: {max_time_ms}e-3", t)
    if snapshots_ms is not None:
        t = re.sub(r"snapshot_times_s: \[[^]]*\]",
                   "snapshot_times_s: [" + ", ".join(f"{v}e-3" for v in snapshots_ms) + "]", t)
    return t


def run(tag, case_text, args=(), threads=1):
    """Run `case_text` into out/studies/<tag>/ with `rbcflow run ... --quiet` plus `args`, or
    reuse the run there if it was this command, case and build. Returns its summary.json (with
    `_wall_s`, the wall time of this call, and `_dir`)."""
    d = os.path.join(OUT, tag)
    os.makedirs(d, exist_ok=True)
    case_path = os.path.join(d, "case.ron")
    cmd = [EXE, "run", case_path, "--out", os.path.join(d, "run"), "--force", "--quiet",
           "--threads", str(threads), *args]
    want = {"cmd": cmd[1:], "case": case_text, "source": source_digest_cached()}
    stamp = os.path.join(d, "cmd.json")
    summ = os.path.join(d, "run", "summary.json")
    t0 = time.monotonic()
    if os.path.exists(stamp) and os.path.exists(summ):
        try:
            if same_run(json.load(open(stamp)), want):
                s = json.load(open(summ))
                if s["status"] in ("completed", "diverged", "over_stretched"):
                    s["_wall_s"], s["_dir"], s["_reused"] = 0.0, os.path.join(d, "run"), True
                    return s
        except (OSError, ValueError, KeyError):
            pass
    open(case_path, "w").write(case_text)
    if os.path.exists(stamp):
        os.remove(stamp)
    print(" ".join(cmd), file=sys.stderr, flush=True)
    subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    s = json.load(open(summ))
    json.dump(want, open(stamp, "w"))
    s["_wall_s"], s["_dir"], s["_reused"] = time.monotonic() - t0, os.path.join(d, "run"), False
    return s


def without_comments(text):
    """A case's text without its `//` comment lines and trailing comments: what the run reads."""
    out = []
    for line in text.splitlines():
        code = line.split("//", 1)[0].rstrip()
        if code:
            out.append(code)
    return "\n".join(out)


def same_run(a, b):
    """Whether two cmd.json records are the same run: the same command, build and case (its
    comments aside)."""
    return (a.get("cmd") == b.get("cmd") and a.get("source") == b.get("source")
            and without_comments(a.get("case", "")) == without_comments(b.get("case", "")))


_DIGEST = None


def source_digest_cached():
    global _DIGEST
    if _DIGEST is None:
        _DIGEST = source_digest()
    return _DIGEST


def pool(jobs, work):
    """Run `work` (a list of zero-argument callables) `jobs` at a time, longest first if they
    carry an `est` attribute; results in the order given."""
    order = sorted(range(len(work)), key=lambda k: -getattr(work[k], "est", 0.0))
    out = [None] * len(work)
    with ThreadPoolExecutor(jobs) as ex:
        futs = {ex.submit(work[k]): k for k in order}
        for f, k in futs.items():
            out[k] = f.result()
    return out


def counts(s):
    """'upper/lower' of a summary, with the pending cells and a stop other than completion."""
    c = s.get("cells") or {}
    txt = f"{c.get('upper', '?')}/{c.get('lower', '?')}"
    notes = []
    if c.get("pending"):
        notes.append(f"{c['pending']} pending")
    if s["status"] != "completed":
        notes.append(s["status"])
    return txt + (f" ({', '.join(notes)})" if notes else "")


def cells_csv(run_dir):
    return list(csv.DictReader(open(os.path.join(run_dir, "cells.csv"))))


def write_csv(path, rows):
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def stretch_record(study, name, s):
    """One line for validation/stretch.csv: the largest spring stretch of a run."""
    c = s.get("cells") or {}
    return {"study": study, "run": name, "status": s["status"],
            "max_stretch": c.get("max_stretch"), "time_s": s["time_s"]}


def append_stretch(study, records):
    """Replace `study`'s rows in validation/stretch_runs.csv by `records`."""
    path = os.path.join(HERE, "stretch_runs.csv")
    rows = []
    if os.path.exists(path):
        rows = [r for r in csv.DictReader(open(path)) if r["study"] != study]
    rows += records
    write_csv(path, rows)
