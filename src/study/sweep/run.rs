//! Running a sweep: each point that needs it as its own `rbcflow run` process, a few at a
//! time, its standard error in the sweep's log directory.

use super::points::Point;
use super::resume::{Earlier, earlier};
use std::path::Path;

/// How [`run_points`] runs a sweep.
pub struct RunPlan<'a> {
    /// The rbcflow executable that runs each point (`rbcflow run`).
    pub exe: &'a Path,
    /// Points run at once.
    pub jobs: usize,
    /// Threads per point.
    pub threads: usize,
    /// Run every point, reusable or not.
    pub force: bool,
}

/// What [`run_points`] did.
pub struct Ran {
    /// Each point's exit code, or `None` where its earlier run was reused.
    pub codes: Vec<Option<i32>>,
    /// How many points ran.
    pub ran: usize,
    /// Wall time of the whole (s).
    pub wall_s: f64,
}

/// Run the points of a sweep that need it ([`earlier`]; all of them with `force`), each as
/// its own `rbcflow run` process into `DIR/<point>/`, `jobs` at a time, its standard error in
/// `DIR/logs/<point>.log`. Says on standard error which points it reuses and why the others
/// run, and reports each point as it ends. An earlier run's files
/// ([`crate::io::clear_run_outputs`]) are deleted before its point runs again, so a rerun
/// that dies cannot leave the old result in the table, nor a rerun that writes less (it
/// diverges sooner, say) leave the old profiles or snapshots beside its own. A point
/// that fails does not stop the others; an I/O error of the sweep itself does (`Err`), with
/// the points already started left to finish.
pub fn run_points(points: &[Point], dir: &Path, plan: &RunPlan) -> Result<Ran, String> {
    let t0 = std::time::Instant::now();
    let mut codes: Vec<Option<i32>> = vec![None; points.len()];
    let earlier: Vec<Earlier> = points.iter().map(|p| earlier(p, dir)).collect();
    let todo: Vec<usize> = (0..points.len())
        .filter(|&i| plan.force || earlier[i] != Earlier::Reusable)
        .collect();
    if !plan.force {
        let count = |e| earlier.iter().filter(|&&x| x == e).count();
        let reused = points.len() - todo.len();
        if reused > 0 {
            eprintln!(
                "sweep       {reused} of {} points already finished in {} (completed or \
                 diverged, by this build); running the other {}",
                points.len(),
                dir.display(),
                todo.len()
            );
        }
        for (e, why) in [
            (
                Earlier::OtherCase,
                "finished, but from another case (the spec, its base case or an override \
                 changed since)",
            ),
            (
                Earlier::OtherBuild,
                "finished, but by a build from other source or by one too old to record its \
                 source (`rbcflow --version` names this one's; `--collect` gathers the old \
                 results as they are)",
            ),
        ] {
            let n = count(e);
            if n > 0 {
                eprintln!("sweep       rerunning {n} point(s) {why}");
            }
        }
    }
    let mut running: Vec<(usize, std::process::Child, std::time::Instant)> = Vec::new();
    let mut next = 0;
    let mut done = 0;
    while done < todo.len() {
        while running.len() < plan.jobs && next < todo.len() {
            let p = &points[todo[next]];
            let log = match std::fs::File::create(p.log_file(dir)) {
                Ok(f) => f,
                Err(e) => return Err(format!("cannot create {}: {e}", p.log_file(dir).display())),
            };
            // An earlier run's files go first: if this run dies before it writes its own
            // summary, the table must not show the old one as this point's result, and
            // profiles, snapshots or a checkpoint of the earlier run must not lie beside
            // the new one's.
            if let Err(e) = crate::io::clear_run_outputs(&p.out_dir(dir)) {
                return Err(format!(
                    "cannot remove the earlier run's files from {}: {e}",
                    p.out_dir(dir).display()
                ));
            }
            // --force: a half-written directory from an interrupted sweep is redone.
            let child = std::process::Command::new(plan.exe)
                .arg("run")
                .arg(p.case_file(dir))
                .arg("--out")
                .arg(p.out_dir(dir))
                .args(["--quiet", "--force", "--threads", &plan.threads.to_string()])
                .stdout(std::process::Stdio::null())
                .stderr(log)
                .spawn();
            match child {
                Ok(ch) => running.push((todo[next], ch, std::time::Instant::now())),
                Err(e) => return Err(format!("cannot start {}: {e}", plan.exe.display())),
            }
            next += 1;
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
        let mut k = 0;
        while k < running.len() {
            match running[k].1.try_wait() {
                Ok(Some(status)) => {
                    let (i, _, started) = running.swap_remove(k);
                    codes[i] = Some(status.code().unwrap_or(-1));
                    done += 1;
                    eprintln!(
                        "[{done}/{}] {:<32} exit {:>3}  {:.1} s",
                        todo.len(),
                        points[i].name,
                        codes[i].unwrap(),
                        started.elapsed().as_secs_f64()
                    );
                }
                Ok(None) => k += 1,
                Err(e) => return Err(format!("waiting for a point: {e}")),
            }
        }
    }
    Ok(Ran {
        codes,
        ran: todo.len(),
        wall_s: t0.elapsed().as_secs_f64(),
    })
}
