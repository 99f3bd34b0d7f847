//! What the study benchmarks share (`benches/study.rs`, `benches/cost_per_pose.rs`): one
//! parametric study run from scratch per sample.

use std::path::Path;
use std::sync::atomic::AtomicBool;

use criterion::{BatchSize, Bencher};
use glenosim::parametric::{run_study, StudyControl, StudyPlan};

/// One sample: every variant of `plan` run with `jobs` threads into a fresh directory under
/// `root` (nothing reused: meshes factorised and compliance built again, as in a user's first
/// run), the directory removed afterwards. `sample` numbers the directories across calls.
pub fn run_study_from_scratch(b: &mut Bencher, plan: &StudyPlan, root: &Path, jobs: usize, sample: &mut usize) {
    let all = plan.shard(None);
    let cancel = AtomicBool::new(false);
    let (on_pose, on_variant) = (|| {}, |_: &glenosim::study::records::VariantRecord, _: bool| {});
    b.iter_batched(
        || {
            *sample += 1;
            let out = root.join(format!("run{sample}"));
            let _ = std::fs::remove_dir_all(&out);
            out
        },
        |out| {
            let control = StudyControl { jobs, cancel: &cancel, on_pose: &on_pose, on_variant: &on_variant, compliance_cache: false };
            let outcome = run_study(plan, &all, &out, control).unwrap();
            assert_eq!(outcome.records.len(), plan.variants.len());
            assert_eq!(outcome.reused, 0);
            let _ = std::fs::remove_dir_all(&out);
        },
        BatchSize::PerIteration,
    )
}
