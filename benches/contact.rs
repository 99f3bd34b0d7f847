//! Contact-engine benchmarks on the default implant mesh (issue 2):
//! - `factorise`: assembly + sparse Cholesky of the glenoid (once per mesh);
//! - `baseline_one_solve`: one pair of triangular solves with the factor: the baseline the
//!   other figures are read against (ratios, since this machine is shared and noisy);
//! - `contact_cold`: the first contact solve of a mesh (compliance columns built on the way);
//! - `contact_warm/<mesh>`: a re-solve for a neighbouring load (as inside a sweep), on the
//!   default mesh and on a mesh with twice the nodes but the same contact-zone size: it costs
//!   milliseconds and does not grow with the mesh.
//! Run: `cargo bench --bench contact`. Plots are off: criterion's plotters backend would need
//! the system font stack that glenosim deliberately does without.

use std::path::Path;

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use faer::Mat;
use glenosim::contact::{ComplianceStore, ContactSettings, SurfaceCompliance};
use glenosim::scenario::LoadedScenario;
use glenosim::solve::{solve_head_equilibrium, NewtonSettings};
use glenosim::study::prepare_implant;
use nalgebra::Vector3;

fn scenario(extra: &str) -> LoadedScenario {
    LoadedScenario::from_str(&format!("{extra}\n[load]\nhead_force_n = [0.0, 0.0, -500.0]\n"), Path::new("bench.toml")).unwrap()
}

const LOAD: [f64; 3] = [0.0, 0.0, -500.0];
const NEIGHBOUR_LOAD: [f64; 3] = [0.0, 30.0, -505.0];

fn benches(c: &mut Criterion) {
    let default = scenario("");
    // Same 0.4 mm contact zone, fine zone of radius 14 mm instead of 10: about twice the nodes.
    let large = scenario("[mesh]\nfine_radius_mm = 14.5\n");

    c.bench_function("factorise/default", |b| b.iter(|| prepare_implant(&default).unwrap()));

    let prepared = prepare_implant(&default).unwrap();
    c.bench_function("baseline_one_solve/default", |b| {
        b.iter_batched(
            || {
                let mut rhs = Mat::<f64>::zeros(prepared.body.stats.free_dofs, 1);
                rhs[(0, 0)] = 1.0;
                rhs
            },
            |mut rhs| prepared.body.solve_in_place(&mut rhs),
            BatchSize::SmallInput,
        )
    });

    let seated = Vector3::new(0.0, 0.0, 24.0);
    let guess = seated + Vector3::new(0.0, 0.0, -0.075);
    let newton = NewtonSettings::default();
    let settings = ContactSettings::default();
    c.bench_function("contact_cold/default", |b| {
        b.iter(|| {
            let store = ComplianceStore::new(&prepared.surface);
            let mut compliance = SurfaceCompliance::new(&prepared.body, &prepared.surface, &store);
            solve_head_equilibrium(&mut compliance, 24.0, Vector3::from(LOAD), guess, &[], &settings, &newton).unwrap()
        })
    });

    let mut group = c.benchmark_group("contact_warm");
    for (name, loaded) in [("default", &default), ("large", &large)] {
        let p = if name == "default" { None } else { Some(prepare_implant(loaded).unwrap()) };
        let implant = p.as_ref().unwrap_or(&prepared);
        eprintln!("{name}: {} nodes, {} free DOFs", implant.mesh.nodes_mm.len(), implant.body.stats.free_dofs);
        let mut compliance = implant.compliance();
        let (state, _) =
            solve_head_equilibrium(&mut compliance, 24.0, Vector3::from(LOAD), guess, &[], &settings, &newton).unwrap();
        // Warm the cache for the neighbour too, as a sweep would have.
        solve_head_equilibrium(&mut compliance, 24.0, Vector3::from(NEIGHBOUR_LOAD), state.head_centre_mm, &state.active, &settings, &newton)
            .unwrap();
        group.bench_function(name, |b| {
            b.iter(|| {
                solve_head_equilibrium(
                    &mut compliance,
                    24.0,
                    Vector3::from(NEIGHBOUR_LOAD),
                    state.head_centre_mm,
                    &state.active,
                    &settings,
                    &newton,
                )
                .unwrap()
            })
        });
    }
    group.finish();
}

criterion_group! {
    name = contact;
    config = Criterion::default().sample_size(10).without_plots();
    targets = benches
}
criterion_main!(contact);
