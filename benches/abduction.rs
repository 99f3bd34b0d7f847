//! The abduction study benchmark (issue 3): the full default study (151 poses × 2 methods,
//! scenarios/tsa_abduction.toml) with the mesh already factorised (`sweep`), against the
//! factorisation of the same mesh measured in the same run (`baseline_factorise`), so that
//! the figure to read is the ratio sweep / factorisation. The compliance columns are rebuilt
//! in every sample (a fresh study), as a user's run would.
//! Run: `cargo bench --bench abduction`.

use std::path::Path;

use criterion::{criterion_group, criterion_main, Criterion};
use glenosim::scenario::LoadedScenario;
use glenosim::study::abduction::{run_abduction_on, setup};
use glenosim::study::prepare_implant;

fn benches(c: &mut Criterion) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/tsa_abduction.toml");
    let loaded = LoadedScenario::from_file(&path).unwrap();
    let checked = setup(&loaded).unwrap();
    c.bench_function("baseline_factorise/default", |b| b.iter(|| prepare_implant(&loaded).unwrap()));
    let mut prepared = prepare_implant(&loaded).unwrap();
    c.bench_function("sweep/tsa_abduction", |b| {
        b.iter(|| {
            prepared.clear_compliance();
            run_abduction_on(&loaded, &checked, &prepared, Default::default()).unwrap()
        })
    });
}

criterion_group! {
    name = abduction;
    config = Criterion::default().sample_size(10).without_plots();
    targets = benches
}
criterion_main!(abduction);
