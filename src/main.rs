//! The `glenosim` command line: a thin layer over the library. Parses arguments, calls the
//! library, prints, maps errors to the exit codes named in `glenosim::exit_status`
//! (0 success, 1 an internal failure, 2 bad input, 3 a study that finished with a pose that
//! did not converge or a variant that failed, 130 stopped by Ctrl-C).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use glenosim::exit_status::ExitStatus;
use glenosim::scenario::LoadedScenario;
use glenosim::study;

mod progress;

#[derive(Parser)]
#[command(name = "glenosim", version, about = "Total shoulder arthroplasty under load: contact, muscles, force sharing")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run the study a scenario describes and write its results.
    Run {
        scenario: PathBuf,
        /// Output directory (default: out/<scenario file stem>/).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Print nothing but errors (no progress bar either).
        #[arg(long, short)]
        quiet: bool,
        /// Threads: variants of a study (and compliance blocks) solved side by side. Default:
        /// the machine's cores.
        #[arg(long, short, value_parser = clap::value_parser!(u16).range(1..))]
        jobs: Option<u16>,
        /// Run only the I-th of N slices of a study's variants (e.g. 2/3); join the slices'
        /// output directories with `glenosim merge`.
        #[arg(long, value_parser = parse_shard)]
        shard: Option<(usize, usize)>,
        /// Keep the surface compliance built on each glenoid in OUT/compliance/<key>.bin and read it
        /// back on a rerun into the same directory (results identical; about 300 MB for the default
        /// study's glenoid).
        #[arg(long)]
        compliance_cache: bool,
    },
    /// Join the output directories of a study's shards into the outputs of the whole study.
    Merge {
        /// The shards' output directories.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Where the whole study is written.
        #[arg(long)]
        out: PathBuf,
    },
    /// Validate a scenario and print it fully resolved, defaults included.
    Check { scenario: PathBuf },
    /// Generate the scenario's implant mesh and write it as Gmsh MSH 4.1.
    Mesh {
        scenario: PathBuf,
        /// Output .msh file.
        #[arg(long, short)]
        output: PathBuf,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let code = match cli.command {
        Command::Run { scenario, out, quiet, jobs, shard, compliance_cache } => {
            let jobs = jobs.map(usize::from).unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
            run(&scenario, out, quiet, jobs, shard, compliance_cache)
        }
        Command::Merge { dirs, out } => merge(&dirs, &out),
        Command::Check { scenario } => check(&scenario),
        Command::Mesh { scenario, output } => mesh(&scenario, &output),
    };
    ExitCode::from(code)
}

fn load(path: &Path) -> Result<LoadedScenario, ExitStatus> {
    LoadedScenario::from_file(path).map_err(|e| {
        eprintln!("error: {e}");
        ExitStatus::BadInput
    })
}

fn check(path: &Path) -> ExitStatus {
    match load(path) {
        Ok(loaded) => {
            println!("# {}: valid. Resolved scenario, defaults included:", path.display());
            print!("{}", loaded.resolved_toml());
            if loaded.scenario.load.is_none() {
                print!("{}", loaded.model_parameters_note());
                print!("{}", loaded.run_time_defaults_note());
            }
            match glenosim::scenario::study::plan(&loaded) {
                Ok(variants) if !variants.is_empty() => {
                    println!("\n# The study's {} variants (each a whole abduction study):", variants.len());
                    for v in &variants {
                        println!("#   {}: {}", v.id(), v.label());
                    }
                    ExitStatus::Success
                }
                Ok(_) => ExitStatus::Success,
                Err(e) => {
                    eprintln!("error: {e}");
                    ExitStatus::BadInput
                }
            }
        }
        Err(code) => code,
    }
}

fn mesh(path: &Path, output: &Path) -> ExitStatus {
    let loaded = match load(path) {
        Ok(l) => l,
        Err(code) => return code,
    };
    let generated = glenosim::mesh::generator::generate_cap(&study::cap_geometry(&loaded), &study::mesh_controls(&loaded))
        .and_then(|m| glenosim::mesh::quality::check(&m).map(|q| (m, q)));
    match generated {
        Ok((m, q)) => match glenosim::mesh::msh_writer::write_msh(&m, output) {
            Ok(()) => {
                println!(
                    "wrote {}: {} nodes, {} tetrahedra, {} articular triangles, min dihedral {:.1}°",
                    output.display(),
                    q.n_nodes,
                    q.n_tets,
                    q.n_articular_faces,
                    q.min_dihedral_deg
                );
                ExitStatus::Success
            }
            Err(e) => {
                eprintln!("error: {e}");
                ExitStatus::BadInput
            }
        },
        Err(e) => {
            eprintln!("error: {}: {e}", path.display());
            ExitStatus::BadInput
        }
    }
}

/// `I/N` with 1 ≤ I ≤ N.
fn parse_shard(text: &str) -> Result<(usize, usize), String> {
    let (i, n) = text.split_once('/').ok_or_else(|| format!("expected I/N (e.g. 2/3), got {text:?}"))?;
    let (i, n): (usize, usize) = (i.trim().parse().map_err(|_| format!("I in I/N must be a whole number, got {i:?}"))?, n.trim().parse().map_err(|_| format!("N in I/N must be a whole number, got {n:?}"))?);
    if n == 0 || i == 0 || i > n {
        return Err(format!("expected 1 ≤ I ≤ N in I/N, got {i}/{n}"));
    }
    Ok((i, n))
}

fn run(path: &Path, out: Option<PathBuf>, quiet: bool, jobs: usize, shard: Option<(usize, usize)>, compliance_cache: bool) -> ExitStatus {
    let loaded = match load(path) {
        Ok(l) => l,
        Err(code) => return code,
    };
    let out_dir = out.unwrap_or_else(|| {
        let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "scenario".into());
        PathBuf::from("out").join(stem)
    });
    if loaded.scenario.study.is_some() {
        return progress::run_parametric(path, &loaded, &out_dir, quiet, jobs, shard, compliance_cache);
    }
    if shard.is_some() {
        eprintln!("error: --shard slices the variants of a study; {} has no [study]", path.display());
        return ExitStatus::BadInput;
    }
    if loaded.scenario.load.is_none() {
        return progress::with_pool(jobs, || run_abduction(path, &loaded, &out_dir, quiet, compliance_cache));
    }
    let result = match study::run_contact_study(&loaded) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {e}");
            return e.exit_status();
        }
    };
    match glenosim::output::write_contact_study(&out_dir, &result, loaded.scenario.output.vtu) {
        Ok(files) => {
            if !quiet {
                let c = &result.summary.contact;
                let t = &result.summary.head.translation_mm;
                println!("{}: {}", path.display(), result.summary.status);
                println!(
                    "  contact force {:.2} N, area {:.2} mm², peak pressure {:.3} MPa, approach {:.5} mm",
                    (c.force_n[0].powi(2) + c.force_n[1].powi(2) + c.force_n[2].powi(2)).sqrt(),
                    c.area_mm2,
                    c.peak_pressure_mpa,
                    c.approach_mm
                );
                println!("  head translation [{:.5}, {:.5}, {:.5}] mm", t[0], t[1], t[2]);
                println!(
                    "  {} Newton iterations, {:.2} s in all; wrote {} in {}",
                    result.summary.solver.newton.iterations,
                    result.summary.solver.total_s,
                    files.join(", "),
                    out_dir.display()
                );
            }
        }
        Err(e) => {
            eprintln!("error: cannot write results to {}: {e}", out_dir.display());
            return ExitStatus::Internal;
        }
    }
    if result.converged {
        ExitStatus::Success
    } else {
        let h = &result.summary.solver.newton;
        eprintln!(
            "warning: the head equilibrium did not converge in {} iterations; residual history (N): {:?}",
            h.iterations, h.residual_history_n
        );
        ExitStatus::Unfinished
    }
}

fn run_abduction(path: &Path, loaded: &LoadedScenario, out_dir: &Path, quiet: bool, compliance_cache: bool) -> ExitStatus {
    let poses = study::abduction::setup(loaded).map(|s| s.poses.len() * loaded.scenario.sharing.methods.len()).unwrap_or(0);
    let bar = progress::bar(poses as u64, quiet);
    let on_pose = || bar.inc(1);
    let control = study::abduction::SweepControl { on_pose: Some(&on_pose), cancel: Some(progress::stop_flag()) };
    let mut cache_read = None;
    let outcome = study::abduction::setup(loaded).and_then(|checked| {
        let prepared = study::prepare_implant(loaded)?;
        if compliance_cache {
            let read = glenosim::output::compliance_cache::read(out_dir, &prepared);
            if !quiet {
                if bar.is_hidden() { eprintln!("{}", read.describe()) } else { bar.println(read.describe()) }
            }
            cache_read = Some(read);
        }
        let result = study::abduction::run_abduction_on(loaded, &checked, &prepared, control)?;
        Ok((result, prepared))
    });
    bar.finish_and_clear();
    let (result, prepared) = match outcome {
        Ok(r) => r,
        Err(study::StudyError::Cancelled) => {
            eprintln!("stopped: nothing written (a sweep is written whole or not at all)");
            return ExitStatus::Stopped;
        }
        Err(e) => {
            eprintln!("error: {e}");
            return e.exit_status();
        }
    };
    let written = glenosim::output::write_abduction_outputs(
        out_dir,
        &path.display().to_string(),
        &loaded.resolved_toml(),
        &loaded.scenario.output,
        &result,
        &prepared,
    );
    let files = match written {
        Ok(f) => f,
        Err(e) => {
            eprintln!("error: cannot write results to {}: {e}", out_dir.display());
            return ExitStatus::Internal;
        }
    };
    if let Some(read) = &cache_read {
        // A cache that cannot be written costs the next run time, not this run's results: a warning.
        match glenosim::output::compliance_cache::write(out_dir, &prepared, read) {
            Ok(Some((file, tiles))) if !quiet => println!("compliance: {tiles} tiles written to {}", file.display()),
            Ok(_) => {}
            Err(e) => eprintln!("warning: cannot write the compliance cache under {}: {e}", out_dir.display()),
        }
    }
    if !quiet {
        let (kind, label) = if result.motion.is_some() { ("motion", "frames") } else { ("abduction study", "poses") };
        println!("{}: {kind}, {} {label} × {} methods in {:.2} s", path.display(), result.poses.len() / result.methods.len().max(1), result.methods.len(), result.total_s);
        for m in glenosim::study::records::method_summaries(&result) {
            let at = match m.peak_joint_force_time_s {
                Some(t) => format!("{t:.2} s ({:.0}°)", m.peak_joint_force_elevation_deg),
                None => format!("{:.0}°", m.peak_joint_force_elevation_deg),
            };
            println!(
                "  {:>6}: {}/{} converged; peak joint force {:.0} N ({:.2} BW) at {at}; SI translation {:.3} to {:.3} mm",
                m.method, m.converged, m.poses, m.peak_joint_force_n, m.peak_joint_force_bw,
                m.translation_si_range_mm[0], m.translation_si_range_mm[1]
            );
        }
        println!("  profile: {}", result.profile.describe());
        println!("  wrote {} in {}", files.join(", "), out_dir.display());
    }
    let bad: Vec<&glenosim::study::abduction::PoseResult> =
        result.poses.iter().filter(|p| p.status != glenosim::study::abduction::PoseStatus::Converged).collect();
    if bad.is_empty() {
        ExitStatus::Success
    } else {
        for p in bad.iter().take(10) {
            let at = p.time_s.map_or_else(|| format!("{}°", p.elevation_deg), |t| format!("{t} s"));
            eprintln!("warning: {} at {at}: {:?}: {}", p.method, p.status, p.message.as_deref().unwrap_or(""));
        }
        if bad.len() > 10 {
            eprintln!("warning: … and {} more poses without a solution (see results.csv)", bad.len() - 10);
        }
        ExitStatus::Unfinished
    }
}

fn merge(dirs: &[PathBuf], out: &Path) -> ExitStatus {
    match glenosim::parametric::merge(dirs, out) {
        Ok(m) => {
            use glenosim::study::records::VariantStatus;
            let (failed, unconverged) = (m.count(VariantStatus::Failed), m.count(VariantStatus::DoneWithUnconverged));
            println!("merged {} slices: {} variants of {} into {}", dirs.len(), m.variants.len(), m.scenario, out.display());
            if failed + unconverged > 0 {
                eprintln!("warning: {failed} variant(s) failed, {unconverged} with unconverged poses (see study_summary.csv)");
                ExitStatus::Unfinished
            } else {
                ExitStatus::Success
            }
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitStatus::BadInput
        }
    }
}
