//! The abduction study benchmark (issues 3 and 12): the full default study (151 poses × 2 methods,
//! scenarios/tsa_abduction.toml) with the mesh already factorised, against the factorisation of
//! the same mesh measured in the same run (`baseline_factorise`), so that the figures to read are
//! the ratios to it:
//!
//! - `sweep`: a user's first run, the compliance columns built again in every sample (a fresh
//!   store);
//! - `sweep_rerun_cached`: a rerun into the same output directory with `--compliance-cache`
//!   (issue 12 part 3): the store read from the cache file the first run wrote
//!   (`output::compliance_cache`), then the sweep; the file's reading is inside the sample.
//!
//! Both sides use the machine's threads (rayon's global pool): the factorisation's supernodal
//! Cholesky, and in the sweep its phases (the foundation passes and the continuation chains side
//! by side, the prebuild's tiles) and the contact solve's dense passes.
//!
//! Run: `cargo bench --bench abduction`.

use std::path::Path;

use criterion::{criterion_group, criterion_main, Criterion};
use glenosim::output::compliance_cache;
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
    // The cache file of the last sample's store, as a first run with --compliance-cache leaves it.
    let out = std::env::temp_dir().join(format!("glenosim-bench-abduction-{}", std::process::id()));
    let first = compliance_cache::read(&out, &prepared);
    compliance_cache::write(&out, &prepared, &first).unwrap().expect("the sweep built compliance");
    c.bench_function("sweep_rerun_cached/tsa_abduction", |b| {
        b.iter(|| {
            prepared.clear_compliance();
            let read = compliance_cache::read(&out, &prepared);
            assert!(read.tiles() > 0, "{}", read.describe());
            run_abduction_on(&loaded, &checked, &prepared, Default::default()).unwrap()
        })
    });
    let _ = std::fs::remove_dir_all(&out);
}

criterion_group! {
    name = abduction;
    config = Criterion::default().sample_size(10).without_plots();
    targets = benches
}
criterion_main!(abduction);
