//! What the command line shows and handles while work runs: the progress bar (indicatif;
//! hidden when stderr is not a terminal, where one line per finished variant is printed
//! instead), Ctrl-C (a first press asks the work to stop cleanly, a second ends the process),
//! the thread pool of `--jobs`, and the run of a parametric study.

use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::OnceLock;
use std::time::Instant;

use glenosim::study::records::{VariantRecord, VariantStatus};
use glenosim::parametric::{run_study, StudyControl, StudyPlan};
use glenosim::exit_status::ExitStatus;
use glenosim::scenario::LoadedScenario;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// Set by the first Ctrl-C. The handler is installed on first use.
pub fn stop_flag() -> &'static AtomicBool {
    static STOP: AtomicBool = AtomicBool::new(false);
    static INSTALLED: OnceLock<()> = OnceLock::new();
    INSTALLED.get_or_init(|| {
        let _ = ctrlc::set_handler(|| {
            if STOP.swap(true, Ordering::SeqCst) {
                eprintln!("\nstopped at once (second Ctrl-C); files being written may be left as temporary files");
                std::process::exit(ExitStatus::Stopped.code().into());
            }
            eprintln!("\nstopping at the next Newton iteration: unfinished variants are not written (Ctrl-C again to stop at once)");
        });
    });
    &STOP
}

/// A bar of `total` poses on stderr: poses done, rate, time left. Hidden with `quiet`, and
/// by indicatif itself when stderr is not a terminal.
pub fn bar(total: u64, quiet: bool) -> ProgressBar {
    if quiet {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
    bar.set_style(
        ProgressStyle::with_template("{elapsed_precise} [{wide_bar}] {pos}/{len} poses · {per_sec} · {eta} left")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    bar
}

/// Runs `f` on a rayon pool of `jobs` threads (every parallel loop inside uses it).
pub fn with_pool<T: Send>(jobs: usize, f: impl FnOnce() -> T + Send) -> T {
    match rayon::ThreadPoolBuilder::new().num_threads(jobs.max(1)).build() {
        Ok(pool) => pool.install(f),
        Err(_) => f(),
    }
}

/// `glenosim run` of a scenario with `[study]`: plans and checks every variant (exit 2 on
/// bad input, nothing run), runs the selected ones, writes the study's files (a whole study)
/// or its manifest (a shard, or a stopped study).
pub fn run_parametric(
    path: &Path,
    loaded: &LoadedScenario,
    out_dir: &Path,
    quiet: bool,
    jobs: usize,
    shard: Option<(usize, usize)>,
    compliance_cache: bool,
) -> ExitStatus {
    let plan = match StudyPlan::new(loaded) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("error: {e}");
            return e.exit_status();
        }
    };
    let selected = plan.shard(shard);
    let total_poses: usize = selected.iter().map(|&i| plan.poses_of(i)).sum();
    let started = Instant::now();
    let bar = bar(total_poses as u64, quiet);
    let terminal = !bar.is_hidden();
    let done = AtomicUsize::new(0);
    let n_selected = selected.len();
    let on_pose = || bar.inc(1);
    let on_variant = |r: &VariantRecord, reused: bool| {
        let k = done.fetch_add(1, Ordering::Relaxed) + 1;
        if reused {
            bar.inc(plan.poses_of(r.index) as u64);
        }
        if quiet {
            return;
        }
        let what = match (reused, r.status) {
            (true, _) => "kept from an earlier run".to_string(),
            (false, VariantStatus::Done) => format!("done in {:.1} s", r.wall_s),
            (false, VariantStatus::DoneWithUnconverged) => format!("done in {:.1} s, some poses did not converge", r.wall_s),
            (false, VariantStatus::Failed) => format!("FAILED: {}", r.message.as_deref().unwrap_or("")),
        };
        let line = format!("[{k}/{n_selected}] {} ({}): {what}", r.id, r.label);
        if terminal { bar.println(line) } else { eprintln!("{line}") }
    };
    let shard_text = shard.map(|(i, n)| format!(", shard {i}/{n}")).unwrap_or_default();
    if !quiet {
        eprintln!(
            "{}: study of {} variants{shard_text}: running {} on {jobs} thread(s) into {}",
            path.display(),
            plan.variants.len(),
            n_selected,
            out_dir.display()
        );
    }
    let control = StudyControl { jobs, cancel: stop_flag(), on_pose: &on_pose, on_variant: &on_variant, compliance_cache };
    let outcome = match run_study(&plan, &selected, out_dir, control) {
        Ok(o) => o,
        Err(e) => {
            bar.finish_and_clear();
            eprintln!("error: {e}");
            return e.exit_status();
        }
    };
    bar.finish_and_clear();
    let manifest = plan.manifest(shard, outcome.records);
    let (failed, unconverged) = (manifest.count(VariantStatus::Failed), manifest.count(VariantStatus::DoneWithUnconverged));
    if outcome.cancelled {
        eprintln!(
            "stopped: {} of {n_selected} variants finished and kept in {}; run the same command again to finish the rest",
            manifest.variants.len(),
            out_dir.join("variants").display()
        );
        return ExitStatus::Stopped;
    }
    let written = if shard.is_some() {
        glenosim::output::study::write_manifest(out_dir, &manifest).map(|()| vec!["study.json".to_string()])
    } else {
        glenosim::output::study::write_study_outputs(out_dir, &manifest)
    };
    let files = match written {
        Ok(f) => f,
        Err(e) => {
            eprintln!("error: cannot write the study's files into {}: {e}", out_dir.display());
            return ExitStatus::Internal;
        }
    };
    if !quiet {
        println!(
            "{}: {} variants{shard_text} in {:.1} s ({} kept from an earlier run, {failed} failed, {unconverged} with unconverged poses); wrote variants/, {} in {}",
            path.display(),
            n_selected,
            started.elapsed().as_secs_f64(),
            outcome.reused,
            files.join(", "),
            out_dir.display()
        );
        if shard.is_some() {
            println!("  join the shards with: glenosim merge <shard dirs…> --out <dir>");
        }
    }
    for r in manifest.variants.iter().filter(|r| r.status == VariantStatus::Failed) {
        eprintln!("warning: variant {} ({}) failed: {}", r.id, r.label, r.message.as_deref().unwrap_or(""));
    }
    if failed + unconverged > 0 { ExitStatus::Unfinished } else { ExitStatus::Success }
}
