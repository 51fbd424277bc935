//! Emitting a sweep for a batch scheduler: the SLURM job-array script and its list of cases
//! (`--emit`).

use super::points::Point;
use std::path::Path;

/// Quote a word for a POSIX shell.
pub(super) fn sh_quote(s: &str) -> String {
    if !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_./=+:@".contains(c))
    {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', r"'\''"))
    }
}

/// A SLURM job-array script (`sbatch --array`): task k runs line k of `DIR/cases.txt` with
/// `rbcflow run`, exactly as the sweep would. Run one task by hand with
/// `SLURM_ARRAY_TASK_ID=1 bash DIR/sweep.slurm`; gather with `rbcflow sweep ... --collect DIR`.
pub fn slurm_script(exe: &Path, points: &[Point], dir: &Path, threads: usize) -> (String, String) {
    let mut list = String::new();
    for p in points {
        list += &format!("{}\t{}\n", p.case_file(dir).display(), p.name);
    }
    let script = format!(
        "#!/bin/bash\n\
         # Written by `rbcflow sweep --emit`: one array task per line of cases.txt.\n\
         # Submit with: sbatch {dir}/sweep.slurm   (or run one task: SLURM_ARRAY_TASK_ID=1 bash {dir}/sweep.slurm)\n\
         # Gather with: rbcflow sweep <the same inputs> --collect {dir}\n\
         #SBATCH --job-name=rbcflow-sweep\n\
         #SBATCH --array=1-{n}\n\
         #SBATCH --cpus-per-task={threads}\n\
         #SBATCH --output={dir}/logs/%a.log\n\
         set -euo pipefail\n\
         mkdir -p {dir}/logs\n\
         line=$(sed -n \"${{SLURM_ARRAY_TASK_ID}}p\" {list})\n\
         case_file=$(printf '%s' \"$line\" | cut -f1)\n\
         name=$(printf '%s' \"$line\" | cut -f2)\n\
         exec {exe} run \"$case_file\" --out {dir}/\"$name\" --quiet --force --threads {threads}\n",
        dir = sh_quote(&dir.display().to_string()),
        n = points.len(),
        list = sh_quote(&dir.join("cases.txt").display().to_string()),
        exe = sh_quote(&exe.display().to_string()),
    );
    (script, list)
}
