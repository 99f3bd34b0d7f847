//! The `glenosim` command line: a thin layer over the library. Parses arguments, calls the
//! library, prints, maps errors to exit codes (0 success, 2 bad input, 3 a study that
//! finished with a pose that did not converge, 1 an internal failure).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use glenosim::scenario::LoadedScenario;
use glenosim::study;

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
        /// Print nothing but errors.
        #[arg(long, short)]
        quiet: bool,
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
        Command::Run { scenario, out, quiet } => run(&scenario, out, quiet),
        Command::Check { scenario } => check(&scenario),
        Command::Mesh { scenario, output } => mesh(&scenario, &output),
    };
    ExitCode::from(code as u8)
}

fn load(path: &Path) -> Result<LoadedScenario, i32> {
    LoadedScenario::from_file(path).map_err(|e| {
        eprintln!("error: {e}");
        2
    })
}

fn check(path: &Path) -> i32 {
    match load(path) {
        Ok(loaded) => {
            println!("# {}: valid. Resolved scenario, defaults included:", path.display());
            print!("{}", loaded.resolved_toml());
            0
        }
        Err(code) => code,
    }
}

fn mesh(path: &Path, output: &Path) -> i32 {
    let loaded = match load(path) {
        Ok(l) => l,
        Err(code) => return code,
    };
    let generated = glenosim::mesh::generator::generate_cap(&study::cap_geometry(&loaded), &study::mesh_controls(&loaded))
        .and_then(|m| glenosim::mesh::quality::check(&m).map(|q| (m, q)));
    match generated {
        Ok((m, q)) => match glenosim::mesh::gmsh::write_msh(&m, output) {
            Ok(()) => {
                println!(
                    "wrote {}: {} nodes, {} tetrahedra, {} articular triangles, min dihedral {:.1}°",
                    output.display(),
                    q.n_nodes,
                    q.n_tets,
                    q.n_articular_faces,
                    q.min_dihedral_deg
                );
                0
            }
            Err(e) => {
                eprintln!("error: {e}");
                2
            }
        },
        Err(e) => {
            eprintln!("error: {}: {e}", path.display());
            2
        }
    }
}

fn run(path: &Path, out: Option<PathBuf>, quiet: bool) -> i32 {
    let loaded = match load(path) {
        Ok(l) => l,
        Err(code) => return code,
    };
    let out_dir = out.unwrap_or_else(|| {
        let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "scenario".into());
        PathBuf::from("out").join(stem)
    });
    if loaded.scenario.load.is_none() {
        return run_abduction(path, &loaded, &out_dir, quiet);
    }
    let result = match study::run_contact_study(&loaded) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {e}");
            return e.exit_code();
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
            return 1;
        }
    }
    if result.converged {
        0
    } else {
        let h = &result.summary.solver.newton;
        eprintln!(
            "warning: the head equilibrium did not converge in {} iterations; residual history (N): {:?}",
            h.iterations, h.residual_history_n
        );
        3
    }
}

fn run_abduction(path: &Path, loaded: &LoadedScenario, out_dir: &Path, quiet: bool) -> i32 {
    let (result, prepared) = match study::abduction::run_abduction_study(loaded, Default::default()) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {e}");
            return e.exit_code();
        }
    };
    let written = glenosim::output::write_abduction_study(out_dir, &path.display().to_string(), &result)
        .and_then(|mut files| {
            files.extend(write_abduction_extras(path, loaded, out_dir, &result, &prepared)?);
            Ok(files)
        });
    let files = match written {
        Ok(f) => f,
        Err(e) => {
            eprintln!("error: cannot write results to {}: {e}", out_dir.display());
            return 1;
        }
    };
    if !quiet {
        println!("{}: abduction study, {} poses × {} methods in {:.2} s", path.display(), result.poses.len() / result.methods.len().max(1), result.methods.len(), result.total_s);
        for m in glenosim::output::method_summaries(&result) {
            println!(
                "  {:>6}: {}/{} converged; peak joint force {:.0} N ({:.2} BW) at {:.0}°; SI translation {:.3} to {:.3} mm",
                m.method, m.converged, m.poses, m.peak_joint_force_n, m.peak_joint_force_bw, m.peak_joint_force_elevation_deg,
                m.translation_si_range_mm[0], m.translation_si_range_mm[1]
            );
        }
        println!("  wrote {} in {}", files.join(", "), out_dir.display());
    }
    let bad: Vec<&glenosim::study::abduction::PoseResult> =
        result.poses.iter().filter(|p| p.status != glenosim::study::abduction::PoseStatus::Converged).collect();
    if bad.is_empty() {
        0
    } else {
        for p in bad.iter().take(10) {
            eprintln!("warning: {} at {}°: {:?}: {}", p.method, p.elevation_deg, p.status, p.message.as_deref().unwrap_or(""));
        }
        if bad.len() > 10 {
            eprintln!("warning: … and {} more poses without a solution (see results.csv)", bad.len() - 10);
        }
        3
    }
}

/// The optional outputs of an abduction study (`[output]` figures, report, paraview); returns
/// what was written, relative to `out_dir` (directories summarised).
fn write_abduction_extras(
    path: &Path,
    loaded: &LoadedScenario,
    out_dir: &Path,
    result: &glenosim::study::abduction::AbductionResult,
    prepared: &study::PreparedImplant,
) -> std::io::Result<Vec<String>> {
    use glenosim::output::{figures, paraview, report};
    let out = &loaded.scenario.output;
    let angles = &out.pressure_map_angles_deg;
    let mut written = Vec::new();
    let figures = if out.figures {
        let f = figures::write_study_figures(&out_dir.join("figures"), result, &prepared.surface, angles)?;
        written.push(format!("figures/ ({} SVG + PNG)", f.len()));
        f
    } else if out.report {
        figures::render_study_figures(result, &prepared.surface, angles)?
    } else {
        Vec::new()
    };
    if out.report {
        written.push(report::write_report(out_dir, &path.display().to_string(), &loaded.resolved_toml(), result, &figures)?);
    }
    if out.paraview {
        let pvd = paraview::write_paraview_series(&out_dir.join("paraview"), result, &prepared.mesh, &prepared.surface)?;
        written.push(format!("paraview/ ({})", pvd.join(", ")));
    }
    Ok(written)
}
