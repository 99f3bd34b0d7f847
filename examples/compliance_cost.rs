//! What the surface compliance costs on the default mesh (issue 12): the rows a partial forward
//! solve keeps, one factorisation against full solves with the factor in batches of several sizes
//! (seconds per right-hand side, one thread), then the default sweep on a fresh store: blocks and
//! tiles built, surface nodes forward-solved against the nodes some contact solve read.
//! Run: `cargo run --release --example compliance_cost [SCENARIO]`.

use std::path::PathBuf;
use std::time::Instant;

use faer::{Mat, Par};
use glenosim::scenario::LoadedScenario;
use glenosim::study::abduction::{run_abduction_on, setup};
use glenosim::study::prepare_implant;

fn main() {
    let path = std::env::args().nth(1).map(PathBuf::from).unwrap_or_else(|| PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/tsa_abduction.toml")));
    let loaded = LoadedScenario::from_file(&path).unwrap();
    let t0 = Instant::now();
    let prepared = prepare_implant(&loaded).unwrap();
    let prepare_s = t0.elapsed().as_secs_f64();
    let body = &prepared.body;
    let n_free = body.stats.free_dofs;
    println!(
        "free DOFs {n_free}, surface nodes {}, blocks {}; prepare_implant {prepare_s:.2} s (factorisation {:.2} s)",
        prepared.surface.len(),
        prepared.compliance.n_blocks(),
        body.stats.factorisation_s
    );
    // Rows a partial forward solve keeps (the elimination-tree reach), one surface node at a time.
    let reach: Vec<usize> = (0..prepared.surface.len())
        .step_by(7)
        .map(|i| {
            let d = body.free_dof(prepared.surface.mesh_nodes[i]).unwrap();
            body.forward_unit_solves(&[d, d + 1, d + 2]).nrows()
        })
        .collect();
    println!(
        "partial forward solve of one surface node: {:.0} of {n_free} rows on average ({} sampled, largest {}); ordering {}, {} factor entries",
        reach.iter().sum::<usize>() as f64 / reach.len() as f64,
        reach.len(),
        reach.iter().max().unwrap(),
        body.stats.ordering,
        body.stats.factor_nonzeros
    );
    for &rhs in &[1usize, 3, 12, 24, 48, 96, 192, 384] {
        let mut m = Mat::<f64>::zeros(n_free, rhs);
        for c in 0..rhs {
            let node = prepared.surface.mesh_nodes[(c * 37) % prepared.surface.len()];
            if let Some(d) = body.free_dof(node) {
                m[(d + c % 3, c)] = 1.0;
            }
        }
        let reps = (384 / rhs).clamp(1, 32);
        let t = Instant::now();
        for _ in 0..reps {
            let mut x = m.clone();
            body.solve_in_place_with(&mut x, Par::Seq);
        }
        let per = t.elapsed().as_secs_f64() / (reps * rhs) as f64;
        println!("batch {rhs:4} RHS: {:.2} ms per RHS = 1/{:.0} of the factorisation", per * 1e3, body.stats.factorisation_s / per);
    }
    let checked = setup(&loaded).unwrap();
    let t = Instant::now();
    let r = run_abduction_on(&loaded, &checked, &prepared, Default::default()).unwrap();
    let sweep_s = t.elapsed().as_secs_f64();
    let p = &r.profile;
    println!(
        "sweep {sweep_s:.1} s = {:.1}x prepare_implant; prebuild {:.1} s ({} blocks), contact {:.1} s ({} solves)",
        sweep_s / prepare_s,
        p.prebuild_s,
        p.prebuild_blocks,
        p.totals.contact_s,
        p.totals.contact_solves
    );
    println!("in poses: compliance {:.1} s ({} blocks, {} tiles); tiles built in all {}", p.totals.compliance_s, p.totals.compliance_blocks, p.totals.compliance_tiles, prepared.compliance.tiles_built());
    println!(
        "surface nodes forward-solved {}, read by a contact solve {} (of {})",
        prepared.compliance.nodes_built(),
        prepared.compliance.nodes_read(),
        prepared.surface.len()
    );
}
