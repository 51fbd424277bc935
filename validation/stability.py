#!/usr/bin/env python3
"""Where the solver holds and where it breaks: tau, Mach, membrane stiffness, 80 cells, cells
next to a wall.

    cargo build --release && python3 validation/stability.py [--rbcflow PATH] [--only AXES]

Runs `rbcflow run CASE --out DIR --quiet --threads 1` over each axis (small generated case
files where no command-line override exists) into out/stability/ (ignored by git), classifies
every run and writes validation/stability.csv (one row per run) and validation/stability.md.

Outcomes:
  held     exit 0, summary status "completed", no NaN/inf anywhere in what was written;
  stopped  exit 3, status "diverged", stderr names the step, the time and the reason (and the
           place: a node position, or the cell in the reason), matching summary.json, and no
           NaN/inf anywhere in what was written;
  guard    exit 4, status "over_stretched": a spring went past monitor.max_stretch, which is
           not a blow-up (the Hookean membrane has left its range), stderr and summary.json
           name the cell, the spring and the time, and nothing non-finite was written;
  FAILED   anything else: a panic, another exit code, a time-out, NaN/inf in a file, a
           message that does not say where and why.

Every CSV and PVD file is searched for NaN/inf values, every JSON file parsed for NaN/Infinity
numbers (not words: a reason may say "NaN"); every .vti/.vtp has its tags searched
the same way and its binary (base64) data arrays decoded and checked for non-finite numbers.

--only tau,mach,stiffness,hct80,wall runs a subset (the other axes' rows are kept from an
existing stability.csv); --report-only rewrites stability.md from stability.csv.
"""
import argparse
import array
import base64
import csv
import json
import math
import os
import re
import resource
import shutil
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
HERE = os.path.join(ROOT, "validation")
CASES = os.path.join(ROOT, "cases")
EMPTY = os.path.join(CASES, "empty_asymmetric.ron")
SINGLE = os.path.join(CASES, "single_cell_channel.ron")
COMMAND = "cargo build --release && python3 validation/stability.py"

# The axes.
TAUS = [0.505, 0.51, 0.55, 0.8, 1.0, 2.0, 5.0, 10.0, 20.0]
TAU_DX = 0.5e-6
TAU_UNTIL = 1.0e-4
TAU_STEADY_MIN = 0.8  # to-steady runs for tau >= this (below, steady state costs minutes)
MACH_TARGETS = [0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.8, 1.0]
MACH_SETS = [(1.0e-6, "trt"), (1.0e-6, "bgk"), (0.5e-6, "trt")]
MACH_UNTIL = 1.0e-3
RELAXED_MACH = 100.0
# J/m: the literal reading of the paper's softest constant, the paper's three over the 1 cm
# depth (the shipped reading), and stiffer membranes up to where the explicit step breaks.
K_BS = ["3.0e-13", "3.0e-11", "1.0e-10", "3.0e-10", "1.0e-9", "3.0e-9", "1.0e-8"]
# The shipped membrane constant, as the case files write it.
SHIPPED_KB = "k_b: Slab(energy_j: 3.0e-13, depth_m: 1.0e-2)"
K_B_DXS = [0.5e-6, 0.25e-6]
K_B_UNTIL = 5.0e-4
HCT_RUNS = [  # (case, k_b, dx, until)
    ("asym_hct80", "3.0e-13", 0.5e-6, 3.0e-4),
    ("asym_hct80", "3.0e-11", 0.5e-6, 3.0e-4),
    ("sym_hct80", "3.0e-11", 0.5e-6, 3.0e-4),
    ("asym_hct80", "3.0e-11", 0.25e-6, 2.5e-5),
]
WALL_DXS = [0.5e-6, 0.25e-6]
WALL_KB = "3.0e-11"
WALL_UNTIL = 5.0e-4
WALL_Y_M = 10.0e-6  # lower wall of the straight channel
CONTACT_RANGE_M = 0.5e-6  # the default r_c

FIELDS = [
    "axis", "label", "case", "dx_m", "tau", "collision", "max_mach", "k_b", "setup", "until_s",
    "est_mach", "exit_code", "status", "reason", "outcome", "why", "steps", "time_s",
    "mach_end", "parent_m2_s", "upper_m2_s", "lower_m2_s", "ratio", "div_step", "div_time_s",
    "div_x_m", "div_y_m", "place", "files_checked", "vtk_arrays_checked", "nonfinite",
    "area_drift_max_rel", "max_deformation", "gap_start_dx", "gap_min_dx", "wall_s", "cpu_s",
    "cmd",
]

TOKEN = re.compile(r"(?i)(?<![a-z])(nan|[+-]?inf(inity)?)(?![a-z])")
# A CSV field (or one entry of a ';'-separated list in one) or an XML attribute value that
# is not a finite number.
NONFINITE = re.compile(r"(?i)[+-]?(nan|inf|infinity)")
FIELD_SPLIT = re.compile(r"[,;\s=]+")
DIVERGED = re.compile(
    r"the run diverged at step (\d+) \(t = (\S+) s\)"
    r"(?: at \(x, y\) = \((\S+), (\S+)\) m)?: (.+)"
)


def rel(p):
    return os.path.relpath(p, ROOT)


class Runner:
    def __init__(self, binary, scratch, timeout):
        self.bin = binary
        self.scratch = scratch
        self.timeout = timeout
        self.cases = os.path.join(scratch, "cases")
        os.makedirs(self.cases, exist_ok=True)

    def info(self, case, extra):
        cmd = [self.bin, "info", case, "--json"] + extra
        p = subprocess.run(cmd, capture_output=True, text=True, check=True)
        return json.loads(p.stdout)

    def write_case(self, name, text):
        path = os.path.join(self.cases, name + ".ron")
        with open(path, "w") as f:
            f.write(text)
        return path

    def run(self, axis, label, case, extra, params):
        out = os.path.join(self.scratch, axis, label)
        if os.path.exists(out):
            shutil.rmtree(out)
        os.makedirs(os.path.dirname(out), exist_ok=True)
        cmd = [self.bin, "run", case, "--out", out, "--quiet", "--threads", "1"] + extra
        print(f"[{axis}] {label}: {' '.join(rel(c) if os.path.isabs(c) else c for c in cmd[1:])}",
              file=sys.stderr, flush=True)
        r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.monotonic()
        timed_out = False
        try:
            p = subprocess.run(cmd, capture_output=True, text=True, timeout=self.timeout)
            code, err = p.returncode, p.stderr
        except subprocess.TimeoutExpired as e:  # the child is killed (SIGKILL)
            timed_out = True
            code = None
            err = e.stderr.decode() if isinstance(e.stderr, bytes) else (e.stderr or "")
        wall = time.monotonic() - t0
        r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
        row = {k: "" for k in FIELDS}
        row.update(params)
        row.update(axis=axis, label=label, case=rel(case), wall_s=f"{wall:.2f}",
                   cpu_s=f"{cpu:.2f}",
                   cmd=" ".join(["rbcflow"] + [rel(c) if os.path.isabs(c) else c
                                               for c in cmd[1:]]))
        classify(row, out, code, err, timed_out, self.timeout)
        print(f"    -> {row['outcome']} {row['why']} (exit {row['exit_code']}, "
              f"{row['steps']} steps, {cpu:.1f} s CPU)", file=sys.stderr, flush=True)
        return row


def g(v, fmt="{:.4g}"):
    return "" if v is None else fmt.format(v)


def scan_outputs(out):
    """Search every file written for NaN/inf. Returns (files, arrays, problems, vtp_min_y)."""
    files = arrays = 0
    problems = []
    min_y = []  # per .vtp: lowest membrane node
    for dirpath, _, names in os.walk(out):
        for n in sorted(names):
            path = os.path.join(dirpath, n)
            short = os.path.relpath(path, out)
            if n.endswith(".json"):
                # Numbers only: a diverged run's `reason` may say "NaN" in words.
                files += 1
                found = []
                with open(path) as f:
                    try:
                        json.load(f, parse_constant=found.append)
                    except ValueError as e:
                        problems.append(f"{short}: not valid JSON ({e})")
                if found:
                    problems.append(f"{short}: {len(found)} NaN/Infinity numbers")
            elif n.endswith((".csv", ".pvd")):
                files += 1
                with open(path, errors="replace") as f:
                    text = f.read()
                hits = sum(1 for t in FIELD_SPLIT.split(text) if NONFINITE.fullmatch(t.strip('"')))
                if hits:
                    problems.append(f"{short}: {hits} NaN/inf values")
            elif n.endswith((".vti", ".vtp")):
                files += 1
                with open(path, errors="replace") as f:
                    text = f.read()
                tags = "".join(re.findall(r"<[^>]*>", text))
                hits = len(TOKEN.findall(tags))
                if hits:
                    problems.append(f"{short}: {hits} NaN/inf tokens in the XML")
                header64 = 'header_type="UInt64"' in text
                for m in re.finditer(r"<DataArray([^>]*)>([^<]*)</DataArray>", text):
                    attrs, body = m.group(1), m.group(2).strip()
                    kind = re.search(r'type="(\w+)"', attrs).group(1)
                    fmt = re.search(r'format="(\w+)"', attrs).group(1)
                    name = (re.search(r'Name="([^"]*)"', attrs) or [None, "?"])[1]
                    if kind not in ("Float64", "Float32"):
                        continue
                    arrays += 1
                    if fmt == "ascii":
                        vals = [float(t) for t in body.split()]
                    elif fmt == "binary":
                        raw = base64.b64decode(body)
                        hlen = 8 if header64 else 4
                        nbytes = int.from_bytes(raw[:hlen], "little")
                        vals = array.array("d" if kind == "Float64" else "f")
                        vals.frombytes(raw[hlen:hlen + nbytes])
                    else:
                        problems.append(f"{short}: {name}: format {fmt} not checked")
                        continue
                    bad = sum(1 for v in vals if not math.isfinite(v))
                    if bad:
                        problems.append(f"{short}: {name}: {bad} non-finite values")
                    if n.endswith(".vtp") and name == "Points" and vals:
                        min_y.append(min(vals[1::3]))
    return files, arrays, problems, min_y


def classify(row, out, code, err, timed_out, timeout):
    row["exit_code"] = "" if code is None else str(code)
    summary = None
    sp = os.path.join(out, "summary.json")
    if os.path.exists(sp):
        try:
            with open(sp) as f:
                summary = json.load(f)
        except ValueError as e:
            summary = None
            row["why"] = f"summary.json unreadable: {e}"
    files, arrays, problems, min_y = scan_outputs(out) if os.path.isdir(out) else (0, 0, [], [])
    row["files_checked"] = str(files)
    row["vtk_arrays_checked"] = str(arrays)
    row["nonfinite"] = "; ".join(problems)
    row["_min_y"] = min_y
    if summary:
        row["status"] = summary["status"]
        row["reason"] = summary["reason"]
        row["steps"] = str(summary["steps"])
        row["time_s"] = g(summary["time_s"], "{:.6g}")
        lat = summary["lattice"]
        fl = summary["flux_m2_s"]
        if summary["status"] == "completed":
            row["mach_end"] = g(lat["mach"])
            row["parent_m2_s"] = g(fl["parent"], "{:.6g}")
            row["upper_m2_s"] = g(fl["upper"], "{:.6g}")
            row["lower_m2_s"] = g(fl["lower"], "{:.6g}")
            if fl["upper"] > 0:
                row["ratio"] = g(fl["parent"] / fl["upper"], "{:.5g}")
        d = summary.get("divergence")
        if d:
            row["div_step"] = str(d["step"])
            row["div_time_s"] = g(d["time_s"], "{:.6g}")
            row["div_x_m"] = g(d.get("x_m"))
            row["div_y_m"] = g(d.get("y_m"))
        c = summary.get("cells")
        if c:
            row["area_drift_max_rel"] = g(c["area_drift_max_rel"], "{:.3g}")
    cp = os.path.join(out, "cells.csv")
    if os.path.exists(cp):
        with open(cp) as f:
            rows = list(csv.DictReader(f))
        try:
            row["max_deformation"] = g(max(float(r["max_deformation"]) for r in rows), "{:.3g}")
        except ValueError:
            row["max_deformation"] = "?"
        row["_start_y"] = [float(r["start_y_m"]) for r in rows]

    panicked = "panicked" in err
    if timed_out:
        row["outcome"], row["why"] = "FAILED", f"timed out after {timeout} s (killed)"
    elif panicked:
        row["outcome"], row["why"] = "FAILED", "panic: " + err.strip().splitlines()[0][:200]
    elif problems:
        row["outcome"], row["why"] = "FAILED", "non-finite values written"
    elif summary is None:
        row["outcome"] = "FAILED"
        row["why"] = row["why"] or f"no summary.json (exit {code}): {err.strip()[:200]}"
    elif code == 0 and summary["status"] == "completed":
        row["outcome"] = "held"
    elif code == 4 and summary["status"] == "over_stretched":
        d = summary.get("divergence") or {}
        if re.search(r"\bcell \d+ spring \d+", summary["reason"]) and d.get("step") and \
                "stopped: at step" in err:
            row["outcome"], row["place"] = "guard", re.search(r"\bcell \d+", summary["reason"]).group(0)
        else:
            row["outcome"], row["why"] = "FAILED", "the stretch stop does not say where"
    elif code == 3 and summary["status"] == "diverged":
        m = DIVERGED.search(err)
        d = summary.get("divergence") or {}
        if not m:
            row["outcome"], row["why"] = "FAILED", "stderr does not name the step and reason"
        elif int(m.group(1)) != summary["steps"] or int(m.group(1)) != d.get("step"):
            row["outcome"], row["why"] = "FAILED", "stderr step differs from summary.json"
        elif m.group(5).strip() != summary["reason"]:
            row["outcome"], row["why"] = "FAILED", "stderr reason differs from summary.json"
        else:
            if m.group(3):
                row["place"] = f"({float(m.group(3)) * 1e6:.2f}, {float(m.group(4)) * 1e6:.2f}) um"
            elif re.search(r"\bcells? \d+", summary["reason"]):
                row["place"] = re.search(r"\bcells? \d+( and \d+)?", summary["reason"]).group(0)
            if row["place"]:
                row["outcome"] = "stopped"
            else:
                row["outcome"], row["why"] = "FAILED", "message names no place"
    else:
        row["outcome"] = "FAILED"
        row["why"] = f"exit {code} with status {summary['status']}: {err.strip()[:200]}"


def tau_axis(r):
    rows = []
    for coll in ["bgk", "trt"]:
        for tau in TAUS:
            est = r.info(EMPTY, ["--dx", f"{TAU_DX:g}", "--tau", f"{tau:g}"])["estimate"]["mach"]
            params = dict(dx_m=f"{TAU_DX:g}", tau=f"{tau:g}", collision=coll, max_mach="0.3",
                          until_s=f"{TAU_UNTIL:g}", est_mach=g(est), setup="fixed end time")
            rows.append(r.run("tau", f"{coll}_tau{tau:g}", EMPTY,
                              ["--dx", f"{TAU_DX:g}", "--tau", f"{tau:g}", "--collision", coll,
                               "--until", f"{TAU_UNTIL:g}"], params))
        for tau in [t for t in TAUS if t >= TAU_STEADY_MIN]:
            est = r.info(EMPTY, ["--dx", f"{TAU_DX:g}", "--tau", f"{tau:g}"])["estimate"]["mach"]
            params = dict(dx_m=f"{TAU_DX:g}", tau=f"{tau:g}", collision=coll, max_mach="0.3",
                          until_s="steady", est_mach=g(est), setup="to steady state")
            rows.append(r.run("tau_steady", f"{coll}_tau{tau:g}", EMPTY,
                              ["--dx", f"{TAU_DX:g}", "--tau", f"{tau:g}", "--collision", coll],
                              params))
    return rows


def replace_once(text, old, new, count=1):
    assert text.count(old) == count, (old, text.count(old))
    return text.replace(old, new)


def mach_axis(r):
    rows = []
    relaxed_text = replace_once(open(EMPTY).read(), "max_mach: 0.3,",
                                f"max_mach: {RELAXED_MACH},")
    relaxed = r.write_case("empty_asymmetric_relaxed_mach", relaxed_text)
    for dx, coll in MACH_SETS:
        base = ["--dx", f"{dx:g}", "--collision", coll]
        ma1 = r.info(EMPTY, base + ["--tau", "1"])["estimate"]["mach"]
        for target in MACH_TARGETS:
            # The estimated Mach number is proportional to tau - 1/2 at fixed dx.
            tau = round(0.5 + 0.5 * target / ma1, 4)
            est = r.info(EMPTY, base + ["--tau", f"{tau:g}"])["estimate"]["mach"]
            for case, limit in [(EMPTY, "0.3"), (relaxed, f"{RELAXED_MACH:g}")]:
                params = dict(dx_m=f"{dx:g}", tau=f"{tau:g}", collision=coll, max_mach=limit,
                              until_s=f"{MACH_UNTIL:g}", est_mach=g(est),
                              setup=f"target estimated Ma {target:g}")
                label = f"{coll}_dx{dx:g}_ma{target:g}_limit{limit}"
                rows.append(r.run("mach", label, case,
                                  base + ["--tau", f"{tau:g}", "--until", f"{MACH_UNTIL:g}"],
                                  params))
    return rows


def stiffness_axis(r):
    rows = []
    text = open(SINGLE).read()
    for kb in K_BS:
        path = r.write_case(f"single_cell_kb{kb}", replace_once(text, SHIPPED_KB,
                                                                 f"k_b: {kb}"))
        for dx in K_B_DXS:
            params = dict(dx_m=f"{dx:g}", tau="1", collision="trt", max_mach="0.3", k_b=kb,
                          until_s=f"{K_B_UNTIL:g}", setup="one cell, 4 um below the axis")
            rows.append(r.run("stiffness", f"kb{kb}_dx{dx:g}", path,
                              ["--dx", f"{dx:g}", "--tau", "1", "--until", f"{K_B_UNTIL:g}"],
                              params))
    return rows


def hct_axis(r):
    rows = []
    for name, kb, dx, until in HCT_RUNS:
        src = os.path.join(CASES, "paper", name + ".ron")
        path = r.write_case(f"{name}_kb{kb}",
                            replace_once(open(src).read(), SHIPPED_KB, f"k_b: {kb}", 2))
        params = dict(dx_m=f"{dx:g}", tau="1", collision="trt", max_mach="0.3", k_b=kb,
                      until_s=f"{until:g}", setup=f"{name}: 80 cells")
        rows.append(r.run("hct80", f"{name}_kb{kb}_dx{dx:g}", path,
                          ["--dx", f"{dx:g}", "--tau", "1", "--until", f"{until:g}"], params))
    return rows


def shape_extent(r):
    """Half extents (along x, along y) of the relaxed s* = 0.481 shape, lying flat."""
    path = os.path.join(r.scratch, "shape_0.481.csv")
    subprocess.run([r.bin, "shape", "--reduced-area", "0.481", "--out", path], check=True,
                   capture_output=True)
    with open(path) as f:
        pts = [(float(a["x_m"]), float(a["y_m"])) for a in csv.DictReader(f)]
    xs, ys = [p[0] for p in pts], [p[1] for p in pts]
    cx, cy = sum(xs) / len(xs), sum(ys) / len(ys)
    return cx - min(xs), cy - min(ys)


def wall_axis(r):
    rows = []
    half_x, half_y = shape_extent(r)
    text = open(SINGLE).read()
    for dx in WALL_DXS:
        for orient, half in [("Flat", half_y), ("Upright", half_x)]:
            # (gap in dx, contact on?): contact on needs a gap above its range to be placed.
            variants = [(2.0, False), (1.0, False), (0.5, False)]
            on_gap = max(2.0, CONTACT_RANGE_M / dx + 0.1)
            variants.insert(0, (on_gap, True))
            for gap_dx, contact in variants:
                y = WALL_Y_M + gap_dx * dx + half
                t = replace_once(text, "y_m: 16.0e-6", f"y_m: {y:.6e}")
                t = replace_once(t, SHIPPED_KB + ")", f"k_b: {WALL_KB}, orientation: {orient})")
                if not contact:
                    t = replace_once(t, "kernel: Cosine,",
                                     "kernel: Cosine,\n        contact: (enabled: false),")
                tag = f"{orient}_dx{dx:g}_gap{gap_dx:g}dx_contact{'on' if contact else 'off'}"
                path = r.write_case(f"wall_{tag}", t)
                params = dict(dx_m=f"{dx:g}", tau="1", collision="trt", max_mach="0.3",
                              k_b=WALL_KB, until_s=f"{WALL_UNTIL:g}",
                              setup=f"{orient}, gap {gap_dx:g} dx, contact "
                                    f"{'on' if contact else 'off'}")
                row = r.run("wall", tag, path,
                            ["--dx", f"{dx:g}", "--tau", "1", "--until", f"{WALL_UNTIL:g}"],
                            params)
                if row.get("_start_y"):
                    row["gap_start_dx"] = g((row["_start_y"][0] - half - WALL_Y_M) / dx, "{:.3g}")
                if row["_min_y"]:
                    row["gap_min_dx"] = g((min(row["_min_y"]) - WALL_Y_M) / dx, "{:.3g}")
                rows.append(row)
    return rows


AXES = {"tau": tau_axis, "mach": mach_axis, "stiffness": stiffness_axis, "hct80": hct_axis,
        "wall": wall_axis}
AXIS_OF_ROW = {"tau": "tau", "tau_steady": "tau", "mach": "mach", "stiffness": "stiffness",
               "hct80": "hct80", "wall": "wall"}


# ---------------------------------------------------------------- report


def fnum(s, fmt="{:.3g}"):
    return fmt.format(float(s)) if s not in ("", None) else ""


def cell(r, show=("mach", "ratio")):
    """A compact table cell: outcome, then what matters for it."""
    if r["outcome"] == "held":
        bits = [f"held, {r['steps']} st"]
        if "mach" in show and r["mach_end"]:
            bits.append(f"Ma {fnum(r['mach_end'])}")
        if "ratio" in show and r["ratio"]:
            bits.append(f"ratio {fnum(r['ratio'], '{:.4g}')}")
        return ", ".join(bits)
    if r["outcome"] == "stopped":
        return f"**stopped** at step {r['div_step']}: {short_reason(r['reason'])}"
    if r["outcome"] == "guard":
        return f"guard at step {r['div_step']}: {short_reason(r['reason'])}"
    return f"**FAILED**: {r['why']}"


def short_reason(reason):
    m = re.match(r"Mach number (\S+) above", reason)
    if m:
        return f"Mach {m.group(1)} > limit"
    m = re.match(r"non-positive density \(rho_lat = (\S+)\)", reason)
    if m:
        return f"density <= 0 ({m.group(1)})"
    if reason.startswith("NaN"):
        return "NaN in the fluid"
    m = re.search(r"spring \d+ over-stretched: (\S+) x", reason)
    if m:
        who = re.match(r"cell \d+", reason).group(0)
        return f"{who} over-stretched ({m.group(1)} x l0)"
    return reason


def render(rows, meta):
    by = {}
    for r in rows:
        by.setdefault(r["axis"], []).append(r)
    L = []
    L.append(f"Generated by `{COMMAND}` (raw numbers, one row per run, in `stability.csv`; the "
             f"runs go to `out/stability/`). {meta}")
    L.append("")
    L.append("# Stability at the extremes: where rbcflow holds and where it breaks")
    L.append("")
    L.append("Every run is `rbcflow run CASE --out DIR --quiet --threads 1` plus the overrides "
             "listed (the exact command of each run is in the CSV's `cmd` column). **held**: "
             "exit 0, status `completed`. **stopped**: exit 3, status `diverged`, and stderr "
             "names the step, the time, the place (a node position, or the cell) and the "
             "reason, the same as `summary.json`. **FAILED**: anything else (a panic, another "
             "exit code, a time-out, a message without step, place or reason). In every run "
             "each CSV and PVD file was searched for NaN/inf values (a field, or an entry of "
             "a list in a field, that reads nan, inf or infinity), each JSON file parsed and "
             "checked for NaN/Infinity numbers (a `reason` may say NaN in words), and each "
             ".vti/.vtp had its XML tags searched for nan/inf and its binary data arrays "
             "decoded and checked for non-finite numbers; a hit makes the run FAILED.")
    L.append("")
    total_cpu = sum(float(r["cpu_s"]) for r in rows)
    files = sum(int(r["files_checked"] or 0) for r in rows)
    arrays = sum(int(r["vtk_arrays_checked"] or 0) for r in rows)
    counts = {k: sum(1 for r in rows if r["outcome"] == k)
              for k in ("held", "stopped", "guard", "FAILED")}
    nonfinite = [r for r in rows if r["nonfinite"]]
    L.append(f"{len(rows)} runs: {counts['held']} held, {counts['stopped']} stopped cleanly, "
             f"{counts['guard']} stopped at the stretch guard, "
             f"{counts['FAILED']} FAILED; {files} files and {arrays} VTK data arrays checked, "
             f"{len(nonfinite)} runs with NaN/inf in a file. CPU time of all runs: "
             f"{total_cpu:.0f} s.")
    L.append("")

    # --- findings
    L.append("## Findings")
    L.append("")
    L.extend(findings(by))
    L.append("")

    # --- tau
    if "tau" in by:
        L.append("## tau (empty asymmetric bifurcation)")
        L.append("")
        L.append(f"`cases/empty_asymmetric.ron --dx {TAU_DX:g} --tau T --collision C`, "
                 f"first to a fixed end time `--until {TAU_UNTIL:g}` s, then (tau >= "
                 f"{TAU_STEADY_MIN:g}) to the case's steady-state rule. Diffusive scaling keeps "
                 "the physics fixed: dt = (tau - 1/2) dx^2 / (3 nu), so tau only moves the "
                 "lattice Mach number (proportional to tau - 1/2) and the cost (steps inversely "
                 "proportional to it). `Ma` is summary.json's `lattice.mach` (largest node "
                 "speed at the end), `est Ma` the pre-run estimate of `rbcflow info`; "
                 "`ratio` = parent / upper flux at the end. A fixed physical end time is fewer "
                 "steps at larger tau, and the lattice sound speed in SI units falls as "
                 "1 / (tau - 1/2), so the fixed-time ratios at large tau are of a flow whose "
                 "pressure waves have not settled; the steady columns are the ones to compare.")
        L.append("")
        L.append("| tau | est Ma | BGK, t = 1e-4 s | BGK, steady | TRT, t = 1e-4 s | TRT, steady |")
        L.append("|---|---|---|---|---|---|")
        fixed = {(r["collision"], r["tau"]): r for r in by["tau"]}
        steady = {(r["collision"], r["tau"]): r for r in by.get("tau_steady", [])}
        for tau in TAUS:
            t = f"{tau:g}"
            fb, ft = fixed.get(("bgk", t)), fixed.get(("trt", t))
            sb, st = steady.get(("bgk", t)), steady.get(("trt", t))
            est = (fb or ft)["est_mach"]
            L.append(f"| {t} | {fnum(est)} | {cell(fb) if fb else ''} | "
                     f"{cell(sb) if sb else '(not run)'} | {cell(ft) if ft else ''} | "
                     f"{cell(st) if st else '(not run)'} |")
        L.append("")

    # --- mach
    if "mach" in by:
        L.append("## Mach number (coarse dx, large tau)")
        L.append("")
        L.append(f"`cases/empty_asymmetric.ron --dx DX --tau T --collision C --until "
                 f"{MACH_UNTIL:g}`, tau chosen from `rbcflow info` so that the estimated Mach "
                 "number (the plane-Poiseuille peak of the widest cross-section, an upper "
                 "bound) hits the target; once with the case's `monitor.max_mach: 0.3` and "
                 f"once with the check relaxed to `max_mach: {RELAXED_MACH:g}` (a generated "
                 "copy of the case), so that only NaN or a non-positive density stops it.")
        L.append("")
        L.append("| dx (um) | collision | target | tau | est Ma | max_mach 0.3 | "
                 f"max_mach {RELAXED_MACH:g} (relaxed) |")
        L.append("|---|---|---|---|---|---|---|")
        idx = {}
        for r in by["mach"]:
            idx.setdefault((r["dx_m"], r["collision"], r["setup"]), {})[r["max_mach"]] = r
        for (dx, coll, setup), pair in idx.items():
            a = pair.get("0.3")
            b = pair.get(f"{RELAXED_MACH:g}")
            any_ = a or b
            L.append(f"| {float(dx) * 1e6:g} | {coll} | {setup.split()[-1]} | {any_['tau']} | "
                     f"{fnum(any_['est_mach'])} | {cell(a) if a else ''} | "
                     f"{cell(b) if b else ''} |")
        L.append("")

    # --- stiffness
    if "stiffness" in by:
        L.append("## Membrane stiffness (one cell in the straight channel)")
        L.append("")
        L.append(f"`cases/single_cell_channel.ron` with `k_b` replaced (generated copies), "
                 f"`--dx DX --tau 1 --until {K_B_UNTIL:g}`; TRT, so dt = 3.47e-8 s at "
                 "dx = 0.5 um and 8.68e-9 s at 0.25 um. 3e-13 J/m is the literal reading of "
                 "the paper's softest constant (its 3e-13 \"N m\" as J/m); 3e-11, 1e-10 and "
                 "3e-10 J/m are the paper's three over the 1 cm depth, the shipped reading. "
                 "`L/T` is the largest length/thickness the cell reached, `area drift` the "
                 "largest relative area change.")
        L.append("")
        L.append("| k_b (J/m) | dx (um) | outcome | reached | area drift | L/T |")
        L.append("|---|---|---|---|---|---|")
        for r in by["stiffness"]:
            L.append(f"| {r['k_b']} | {float(r['dx_m']) * 1e6:g} | {cell(r, ())} | "
                     f"t = {fnum(r['time_s'])} s | {r['area_drift_max_rel']} | "
                     f"{r['max_deformation']} |")
        L.append("")

    # --- hct
    if "hct80" in by:
        L.append("## 80 cells (hematocrit 32 %)")
        L.append("")
        L.append("`cases/paper/{asym,sym}_hct80.ron` with `k_b` replaced, `--dx DX --until T`.")
        L.append("")
        L.append("| case | k_b (J/m) | dx (um) | until (s) | outcome | reached | area drift | "
                 "L/T | CPU (s) |")
        L.append("|---|---|---|---|---|---|---|---|---|")
        for r in by["hct80"]:
            L.append(f"| {r['setup'].split(':')[0]} | {r['k_b']} | {float(r['dx_m']) * 1e6:g} | "
                     f"{r['until_s']} | {cell(r, ('mach',))} | t = {fnum(r['time_s'])} s | "
                     f"{r['area_drift_max_rel']} | {r['max_deformation']} | {r['cpu_s']} |")
        L.append("")

    # --- wall
    if "wall" in by:
        L.append("## A cell next to the wall")
        L.append("")
        L.append(f"`cases/single_cell_channel.ron` with the cell's `y_m` set so that its lowest "
                 f"node starts GAP above the lower wall (y = 10 um), `k_b = {WALL_KB}`, "
                 f"`--dx DX --until {WALL_UNTIL:g}`. The cosine kernel reaches 2 dx from a node, "
                 "so below a gap of 2 dx the membrane spreads force onto wall nodes and "
                 "interpolates their zero velocity. Contact (default range 0.5 um) refuses a "
                 "start closer than its range, so the closer starts switch it off. `start` is "
                 "the gap measured from the placed cell (cells.csv), `closest` the lowest node "
                 "over the VTK snapshots (every 2.5e-4 s and the end), both in dx.")
        L.append("")
        L.append("| dx (um) | orientation | contact | gap asked (dx) | start (dx) | closest (dx) "
                 "| outcome | L/T |")
        L.append("|---|---|---|---|---|---|---|---|")
        for r in by["wall"]:
            s = r["setup"].split(", ")
            L.append(f"| {float(r['dx_m']) * 1e6:g} | {s[0]} | {s[2].split()[-1]} | "
                     f"{s[1].split()[1]} | {r['gap_start_dx']} | {r['gap_min_dx']} | "
                     f"{cell(r, ())} | {r['max_deformation']} |")
        L.append("")
    if nonfinite:
        L.append("## NaN/inf found in files")
        L.append("")
        for r in nonfinite:
            L.append(f"- {r['axis']} {r['label']}: {r['nonfinite']}")
        L.append("")
    return "\n".join(L) + "\n"


def findings(by):
    """The paragraph of findings, built from the rows (no number is typed in)."""
    out = []

    def rows_of(axis, **kw):
        return [r for r in by.get(axis, []) if all(r[k] == v for k, v in kw.items())]

    failed = [r for rs in by.values() for r in rs if r["outcome"] == "FAILED"]
    if failed:
        out.append("- **Failures** (neither held nor stopped cleanly): " + "; ".join(
            f"{r['axis']} {r['label']} ({r['why']})" for r in failed) + ".")
    else:
        out.append("- No run failed badly: every run either held, stopped with exit code 3 "
                   "and a `diverged` summary naming step, time, place and reason, or stopped at "
                   "the stretch guard with exit code 4 (`over_stretched`, naming the cell and "
                   "the spring); no NaN/inf in any file.")
    if "tau" in by:
        parts = []
        for coll in ["bgk", "trt"]:
            rs = rows_of("tau", collision=coll)
            held = [float(r["tau"]) for r in rs if r["outcome"] == "held"]
            stop = [r for r in rs if r["outcome"] == "stopped"]
            s = f"{coll.upper()} held from tau = {min(held):g} to {max(held):g}" if held else \
                f"{coll.upper()} never held"
            if stop:
                s += " and stopped at " + ", ".join(
                    f"tau = {r['tau']} ({short_reason(r['reason'])}, step {r['div_step']})"
                    for r in stop)
            parts.append(s)
        ref = rows_of("tau_steady", collision="trt", tau="1")
        txt = "- **tau** (dx = 0.5 um, fixed end time): " + "; ".join(parts) + "."
        if ref and ref[0]["ratio"]:
            rr = float(ref[0]["ratio"])
            devs = []
            for r in by.get("tau_steady", []):
                if r["outcome"] == "held" and r["ratio"]:
                    devs.append((abs(float(r["ratio"]) / rr - 1), r))
            if devs:
                worst = max(devs, key=lambda d: d[0])
                low = min(TAUS)
                if all(r["outcome"] == "held" for r in by["tau"] if float(r["tau"]) == low):
                    txt += (f" Low tau costs steps, not stability: both held at tau = {low:g} "
                            f"({rows_of('tau', tau=f'{low:g}')[0]['steps']} steps).")
                txt += (f" Run to steady state, the flow ratio moves from TRT tau = 1's "
                        f"{rr:.4g} by up to {100 * worst[0]:.2g} % "
                        f"({worst[1]['collision'].upper()}, tau = {worst[1]['tau']}): "
                        "large tau holds but is not accurate.")
            stops = [r for r in by.get("tau_steady", []) if r["outcome"] == "stopped"]
            if stops:
                txt += " To steady state, " + ", ".join(
                    f"{r['collision'].upper()} tau = {r['tau']} stopped ({short_reason(r['reason'])})"
                    for r in stops) + "."
        out.append(txt)
    if "mach" in by:
        parts = []
        for dx, coll in MACH_SETS:
            rs = rows_of("mach", dx_m=f"{dx:g}", collision=coll)
            d = [r for r in rs if r["max_mach"] == "0.3"]
            rel_ = [r for r in rs if r["max_mach"] != "0.3"]
            held_ma = [float(r["mach_end"]) for r in d if r["outcome"] == "held" and r["mach_end"]]
            first_stop = next((r for r in d if r["outcome"] == "stopped"), None)
            relaxed_held = [r for r in rel_ if r["outcome"] == "held"]
            relaxed_break = next((r for r in rel_ if r["outcome"] != "held"), None)
            s = f"dx = {dx * 1e6:g} um {coll.upper()}: "
            s += (f"held up to a measured Ma of {max(held_ma):.3g}" if held_ma else "never held")
            if first_stop:
                s += (f", the check stops it from est. Ma {fnum(first_stop['est_mach'])} "
                      f"(tau = {first_stop['tau']})")
            if relaxed_held:
                top = max(relaxed_held, key=lambda r: float(r["mach_end"] or 0))
                s += f"; relaxed, it held to a measured Ma of {fnum(top['mach_end'])}"
            if relaxed_break:
                s += (f" and broke at est. Ma {fnum(relaxed_break['est_mach'])} "
                      f"({short_reason(relaxed_break['reason']) if relaxed_break['reason'] else relaxed_break['why']}"
                      f", {relaxed_break['outcome']})")
            parts.append(s)
        txt = "- **Mach**: " + "; ".join(parts) + "."
        held = [r for r in by["mach"] if r["outcome"] == "held" and r["mach_end"]]
        if held and all(float(r["mach_end"]) < float(r["est_mach"]) for r in held):
            txt += (" In every run that held the measured peak stayed below the pre-run "
                    "estimate (at most " + f"{max(float(r['mach_end']) / float(r['est_mach']) for r in held):.2f}"
                    + " of it), so an estimate above 0.3 can still run.")
        pairs = {}
        for r in by["mach"]:
            pairs.setdefault((r["dx_m"], r["collision"], r["tau"]), {})[r["max_mach"]] = r
        over = [(p["0.3"], p[f"{RELAXED_MACH:g}"]) for p in pairs.values()
                if len(p) == 2 and p["0.3"]["outcome"] == "stopped"
                and p[f"{RELAXED_MACH:g}"]["outcome"] == "held"
                and float(p[f"{RELAXED_MACH:g}"]["mach_end"]) < 0.3]
        if over:
            txt += (" The check also stops runs whose start-up transient overshoots 0.3 though "
                    "they settle below it: " + ", ".join(
                        f"dx = {float(a['dx_m']) * 1e6:g} um {a['collision'].upper()} tau = "
                        f"{a['tau']} (stopped at step {a['div_step']}, relaxed it ends at Ma "
                        f"{fnum(b['mach_end'])})" for a, b in over) + ".")
        out.append(txt)
    if "stiffness" in by:
        parts = []
        for dx in K_B_DXS:
            rs = rows_of("stiffness", dx_m=f"{dx:g}")
            s = f"dx = {dx * 1e6:g} um: " + ", ".join(
                f"{r['k_b']} {r['outcome']}" + (f" ({short_reason(r['reason'])}, t = "
                                               f"{fnum(r['time_s'])} s)"
                                               if r["outcome"] in ("stopped", "guard") else "")
                for r in rs)
            parts.append(s)
        txt = ("- **Membrane stiffness** (explicit membrane update, so the edge moves with "
               "dt): " + "; ".join(parts) + ".")
        blamed = [r for r in by["stiffness"] if r["outcome"] == "stopped"
                  and not r["reason"].startswith("cell") and r["area_drift_max_rel"]
                  and float(r["area_drift_max_rel"]) > 1.0]
        if blamed:
            txt += (" The stiff runs that stop are reported as a fluid failure (density or NaN "
                    "at a lattice node), though the membrane blew up first: the cell's area "
                    "drift reached " + ", ".join(
                        f"{float(r['area_drift_max_rel']):.2g} (k_b = {r['k_b']}, dx = "
                        f"{float(r['dx_m']) * 1e6:g} um)" for r in blamed)
                    + " by the first check; the fluid is checked before the cells.")
        out.append(txt)
    if "hct80" in by:
        out.append("- **80 cells**: " + "; ".join(
            f"{r['setup'].split(':')[0]} k_b = {r['k_b']} dx = {float(r['dx_m']) * 1e6:g} um "
            f"to {r['until_s']} s: {r['outcome']}"
            + (f" ({short_reason(r['reason'])}, t = {fnum(r['time_s'])} s)"
               if r["outcome"] == "stopped" else "")
            for r in by["hct80"]) + ".")
    if "wall" in by:
        held = [r for r in by["wall"] if r["outcome"] == "held"]
        stop = [r for r in by["wall"] if r["outcome"] != "held"]
        s = f"- **Cells next to a wall**: {len(held)} of {len(by['wall'])} held"
        if held:
            closest = min(held, key=lambda r: float(r["gap_min_dx"] or 1e9))
            s += (f" (closest approach {closest['gap_min_dx']} dx: {closest['setup']}, "
                  f"dx = {float(closest['dx_m']) * 1e6:g} um)")
        if stop:
            s += "; not held: " + "; ".join(
                f"{r['setup']}, dx = {float(r['dx_m']) * 1e6:g} um: {r['outcome']}"
                + (f" ({short_reason(r['reason'])}, t = {fnum(r['time_s'])} s)"
                   if r["outcome"] == "stopped" else f" ({r['why']})") for r in stop)
        out.append(s + ".")
    return out


def git_state(binary):
    when = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime(os.path.getmtime(binary)))
    try:
        head = subprocess.run(["git", "-C", ROOT, "rev-parse", "--short", "HEAD"],
                              capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", ROOT, "status", "--porcelain", "--", "src"],
                               capture_output=True, text=True, check=True).stdout.split("\n")
        dirty = [l[3:] for l in dirty if l.strip()]
    except (OSError, subprocess.CalledProcessError):
        return ""
    s = f"Binary built {when}; at the time of the runs HEAD was {head}"
    if dirty:
        s += " with uncommitted changes in " + ", ".join(f"`{d}`" for d in dirty)
    return s + "."


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rbcflow", default=os.environ.get(
                        "RBCFLOW", os.path.join("target", "release", "rbcflow")),
                    help="the release binary (default $RBCFLOW, else target/release/rbcflow)")
    ap.add_argument("--out", default=os.path.join(ROOT, "out", "stability"),
                    help="scratch directory for the runs (default out/stability)")
    ap.add_argument("--only", default=",".join(AXES), help="comma-separated axes to run")
    ap.add_argument("--timeout", type=float, default=300.0, help="seconds per run")
    ap.add_argument("--report-only", action="store_true")
    a = ap.parse_args()
    csv_path = os.path.join(HERE, "stability.csv")
    md_path = os.path.join(HERE, "stability.md")
    if not a.report_only:
        binary = os.path.abspath(a.rbcflow)
        if not os.path.exists(binary):
            sys.exit(f"no binary at {binary}: run `cargo build --release` first")
        r = Runner(binary, os.path.abspath(a.out), a.timeout)
        only = [x for x in a.only.split(",") if x]
        for x in only:
            if x not in AXES:
                sys.exit(f"unknown axis {x}; axes: {', '.join(AXES)}")
        kept = []
        if os.path.exists(csv_path) and set(only) != set(AXES):
            with open(csv_path) as f:
                kept = [row for row in csv.DictReader(f) if AXIS_OF_ROW[row["axis"]] not in only]
        rows = []
        for x in AXES:
            if x in only:
                rows.extend(AXES[x](r))
            else:
                rows.extend(row for row in kept if AXIS_OF_ROW[row["axis"]] == x)
        with open(csv_path, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=FIELDS, extrasaction="ignore")
            w.writeheader()
            w.writerows(rows)
    with open(csv_path) as f:
        rows = list(csv.DictReader(f))
    meta = git_state(binary) if not a.report_only else ""
    if a.report_only and os.path.exists(md_path):
        m = re.search(r"Binary built .*?\.(?=\n|$)", open(md_path).read())
        meta = m.group(0) if m else ""
    with open(md_path, "w") as f:
        f.write(render(rows, meta))
    print(f"wrote {rel(csv_path)} and {rel(md_path)}", file=sys.stderr)


if __name__ == "__main__":
    main()
