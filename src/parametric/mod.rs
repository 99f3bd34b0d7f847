//! Parametric studies run from start to end: the variants of a `[study]` (planned by
//! `scenario::study`), run in parallel, each a whole abduction study written into its own
//! directory; then the study's tables and figures (`output::study`). Owns the grouping of
//! variants that share an implant, the thread pool (`--jobs`), stopping on request (Ctrl-C)
//! with the finished variants kept, reuse of finished variants on a rerun, slices of a study
//! (`--shard I/N`) and joining them (`merge`).
//!
//! # Sharing between variants
//! Variants whose mesh inputs agree (implant shape, mesh controls or file, material; not the
//! head radius, version or inclination, which only move the head and the muscles) share one
//! `PreparedImplant`: one mesh, one factorisation, one store of compliance. Groups
//! run side by side and the variants of a group run side by side on the same pool; a group's
//! implant is dropped when its last variant is done.
//!
//! # Whole files only
//! A variant is written into `variants/.<id>.partial/` and renamed to `variants/<id>/` when
//! every file is in; a stopped variant leaves nothing. A rerun reuses a variant whose
//! `variant.json` says it finished and whose `scenario.toml` is the variant's resolved
//! scenario byte for byte, so a stopped study completes where it stopped.

use std::collections::BTreeMap;
use std::io;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use rayon::prelude::*;

use crate::output::study::{read_manifest, read_variant_record};
use crate::output::{write_abduction_outputs, write_atomic};
use crate::scenario::study::{fingerprint, plan, Variant};
use crate::scenario::LoadedScenario;
use crate::study::abduction::{run_abduction_on, setup, AbductionSetup, SweepControl};
use crate::study::records::{method_summaries, StudyManifest, VariantRecord, VariantStatus};
use crate::study::{cap_geometry, mesh_controls, prepare_implant, StudyError};

/// A study ready to run: its variants, each checked (`abduction::setup`) before any solve.
pub struct StudyPlan {
    pub variants: Vec<Variant>,
    pub setups: Vec<AbductionSetup>,
    pub fingerprint: String,
    pub keys: Vec<String>,
    /// The study file's text.
    pub scenario_text: String,
    pub scenario_name: String,
    pub figures: bool,
    pub report: bool,
}

impl StudyPlan {
    /// Plans the study of `loaded` (which has `[study]`) and checks every variant's inputs.
    pub fn new(loaded: &LoadedScenario) -> Result<Self, StudyError> {
        let variants = plan(loaded)?;
        let mut setups = Vec::with_capacity(variants.len());
        for v in &variants {
            setups.push(setup(&v.loaded).map_err(|e| StudyError::Input {
                file: loaded.path.display().to_string(),
                message: format!("study variant {} ({}): {}", v.id(), v.label(), loaded.without_file_prefix(&e.to_string())),
            })?);
        }
        let scenario_text = std::fs::read_to_string(&loaded.path).unwrap_or_else(|_| loaded.resolved_toml());
        Ok(Self {
            fingerprint: fingerprint(&variants),
            keys: loaded.scenario.study.as_ref().map(|s| s.vary.keys().cloned().collect()).unwrap_or_default(),
            setups,
            variants,
            scenario_text,
            scenario_name: loaded.path.display().to_string(),
            figures: loaded.scenario.output.figures,
            report: loaded.scenario.output.report,
        })
    }

    /// Indices of the variants in the I-th of N slices (1-based): every N-th variant from
    /// the I-th, so that slices of a study whose variants differ in cost stay balanced.
    pub fn shard(&self, shard: Option<(usize, usize)>) -> Vec<usize> {
        match shard {
            None => (0..self.variants.len()).collect(),
            Some((i, n)) => (0..self.variants.len()).filter(|k| k % n == i - 1).collect(),
        }
    }

    /// Poses a variant solves (elevations × methods).
    pub fn poses_of(&self, index: usize) -> usize {
        self.setups[index].poses.len() * self.variants[index].loaded.scenario.sharing.methods.len()
    }

    /// The manifest of the given records (of this plan).
    pub fn manifest(&self, shard: Option<(usize, usize)>, mut records: Vec<VariantRecord>) -> StudyManifest {
        records.sort_by_key(|r| r.index);
        StudyManifest {
            scenario: self.scenario_name.clone(),
            fingerprint: self.fingerprint.clone(),
            keys: self.keys.clone(),
            variants_total: self.variants.len(),
            shard: shard.map(|(i, n)| [i, n]),
            scenario_text: self.scenario_text.clone(),
            figures: self.figures,
            report: self.report,
            variants: records,
            profile: None,
        }
    }
}

/// What the caller sees and controls while a study runs.
#[derive(Clone, Copy)]
pub struct StudyControl<'a> {
    /// Parallel variants (threads), at least 1.
    pub jobs: usize,
    /// Set to stop: running variants stop at their next Newton iteration and are not written.
    pub cancel: &'a AtomicBool,
    /// Called after every pose solved, from any thread.
    pub on_pose: &'a (dyn Fn() + Sync),
    /// Called when a variant is finished (or found finished: `reused`), from any thread.
    pub on_variant: &'a (dyn Fn(&VariantRecord, bool) + Sync),
    /// Read each glenoid's compliance from `out_dir/compliance/` and write it back after its variants
    /// (`output::compliance_cache`; results identical either way).
    pub compliance_cache: bool,
}

/// What a study run did.
pub struct StudyOutcome {
    /// Records of the selected variants that finished or failed (reused ones included).
    pub records: Vec<VariantRecord>,
    pub reused: usize,
    /// True if stopped on request: some selected variants were not run.
    pub cancelled: bool,
}

/// The directory of variant `id` under a study directory.
pub fn variant_dir(out_dir: &Path, id: &str) -> PathBuf {
    out_dir.join("variants").join(id)
}

/// A finished variant on disk from an earlier run of the same variant, if any.
fn finished_on_disk(out_dir: &Path, variant: &Variant) -> Option<VariantRecord> {
    let dir = variant_dir(out_dir, &variant.id());
    let record = read_variant_record(&dir).ok()?;
    let same = std::fs::read_to_string(dir.join("scenario.toml")).ok()? == variant.loaded.resolved_toml();
    (same && record.status != VariantStatus::Failed && record.index == variant.index).then_some(record)
}

/// The inputs that decide the mesh and its factorisation (not the head, the placement or
/// the muscles): exactly what `prepare_implant` reads (the mesh file or the generator's
/// geometry and controls, and the material). Variants with equal keys share one implant.
fn implant_key(loaded: &LoadedScenario) -> String {
    let material = &loaded.scenario.material;
    match loaded.mesh_path() {
        Some(path) => format!("file {path:?} | {} {}", material.young_modulus_mpa, material.poisson_ratio),
        None => format!(
            "{:?} | {:?} | {} {}",
            cap_geometry(loaded),
            mesh_controls(loaded),
            material.young_modulus_mpa,
            material.poisson_ratio
        ),
    }
}

/// Runs the `selected` variants of `plan` into `out_dir/variants/`, reusing those already
/// finished there. Does not write the study's tables (see `finish_study`).
pub fn run_study(plan: &StudyPlan, selected: &[usize], out_dir: &Path, control: StudyControl) -> Result<StudyOutcome, StudyError> {
    let variants_dir = out_dir.join("variants");
    std::fs::create_dir_all(&variants_dir).map_err(|e| io_error(&variants_dir, e))?;
    remove_partial_dirs(&variants_dir);
    let mut records = Vec::new();
    let mut to_run: BTreeMap<String, Vec<usize>> = BTreeMap::new();
    for &i in selected {
        let v = &plan.variants[i];
        match finished_on_disk(out_dir, v) {
            Some(record) => {
                (control.on_variant)(&record, true);
                records.push(record);
            }
            None => to_run.entry(implant_key(&v.loaded)).or_default().push(i),
        }
    }
    let reused = records.len();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(control.jobs.max(1))
        .thread_name(|i| format!("glenosim-study-{i}"))
        .build()
        .map_err(|e| StudyError::Input { file: plan.scenario_name.clone(), message: format!("cannot start {} threads: {e}", control.jobs) })?;
    let groups: Vec<Vec<usize>> = to_run.into_values().collect();
    let ran: Vec<Option<VariantRecord>> = pool.install(|| {
        groups
            .par_iter()
            .with_max_len(1)
            .flat_map_iter(|members| run_group(plan, members, out_dir, control))
            .collect()
    });
    let cancelled = ran.iter().any(Option::is_none);
    records.extend(ran.into_iter().flatten());
    records.sort_by_key(|r| r.index);
    Ok(StudyOutcome { records, reused, cancelled })
}

/// One implant, prepared once, and the variants on it; `None` for each variant stopped.
fn run_group(plan: &StudyPlan, members: &[usize], out_dir: &Path, control: StudyControl) -> Vec<Option<VariantRecord>> {
    if control.cancel.load(Ordering::Relaxed) {
        return vec![None; members.len()];
    }
    let first = &plan.variants[members[0]];
    let prepared = match catch_unwind(AssertUnwindSafe(|| prepare_implant(&first.loaded))) {
        Ok(Ok(p)) => p,
        outcome => {
            let message = match outcome {
                Ok(Err(e)) => format!("the implant could not be prepared: {e}"),
                _ => "internal error while preparing the implant (a panic); please report it".to_string(),
            };
            return members.iter().map(|&i| Some(write_failed(plan, i, out_dir, message.clone(), 0.0, control))).collect();
        }
    };
    let cache_read = control.compliance_cache.then(|| crate::output::compliance_cache::read(out_dir, &prepared));
    let records: Vec<Option<VariantRecord>> = members
        .par_iter()
        .with_max_len(1)
        .map(|&i| {
            let v = &plan.variants[i];
            let t0 = Instant::now();
            let sweep = SweepControl { on_pose: Some(control.on_pose), cancel: Some(control.cancel) };
            let outcome = catch_unwind(AssertUnwindSafe(|| run_abduction_on(&v.loaded, &plan.setups[i], &prepared, sweep)));
            let wall_s = t0.elapsed().as_secs_f64();
            match outcome {
                Ok(Ok(result)) => {
                    let status =
                        if result.all_converged() { VariantStatus::Done } else { VariantStatus::DoneWithUnconverged };
                    let record = VariantRecord {
                        id: v.id(),
                        index: i,
                        label: v.label(),
                        values: v.values.clone(),
                        status,
                        message: None,
                        methods: method_summaries(&result),
                        wall_s,
                        profile: Some(result.profile.clone()),
                    };
                    let written = write_variant(out_dir, v, &record, |dir| {
                        write_abduction_outputs(
                            dir,
                            &format!("{} ({} {})", plan.scenario_name, v.id(), v.label()),
                            &v.loaded.resolved_toml(),
                            &v.loaded.scenario.output,
                            &result,
                            &prepared,
                        )
                        .map(|_| ())
                    });
                    match written {
                        Ok(()) => {
                            (control.on_variant)(&record, false);
                            Some(record)
                        }
                        Err(e) => Some(write_failed(plan, i, out_dir, format!("results could not be written: {e}"), wall_s, control)),
                    }
                }
                Ok(Err(StudyError::Cancelled)) => None,
                Ok(Err(e)) => Some(write_failed(plan, i, out_dir, e.to_string(), wall_s, control)),
                Err(_) => Some(write_failed(plan, i, out_dir, "internal error in the solver (a panic); please report it".into(), wall_s, control)),
            }
        })
        .collect();
    if let Some(read) = &cache_read {
        // A cache that cannot be written costs the next run time, not this run's results.
        if let Err(e) = crate::output::compliance_cache::write(out_dir, &prepared, read) {
            eprintln!("warning: cannot write the compliance cache under {}: {e}", out_dir.display());
        }
    }
    records
}

/// Records a failed variant: `variants/<id>/` with `variant.json` and `scenario.toml` only.
fn write_failed(plan: &StudyPlan, i: usize, out_dir: &Path, message: String, wall_s: f64, control: StudyControl) -> VariantRecord {
    let v = &plan.variants[i];
    let record = VariantRecord {
        id: v.id(),
        index: i,
        label: v.label(),
        values: v.values.clone(),
        status: VariantStatus::Failed,
        message: Some(message),
        methods: Vec::new(),
        wall_s,
        profile: None,
    };
    // If even this cannot be written the record still reaches the manifest.
    let _ = write_variant(out_dir, v, &record, |_| Ok(()));
    (control.on_variant)(&record, false);
    record
}

/// Writes a variant into `variants/.<id>.partial/` (its files by `write`, then
/// `scenario.toml` and `variant.json`) and renames it to `variants/<id>/`.
fn write_variant(out_dir: &Path, v: &Variant, record: &VariantRecord, write: impl FnOnce(&Path) -> io::Result<()>) -> io::Result<()> {
    fill_variant_dir(out_dir, &v.id(), |partial| {
        write(partial)?;
        write_atomic(&partial.join("scenario.toml"), v.loaded.resolved_toml().as_bytes())?;
        write_atomic(&partial.join("variant.json"), &serde_json::to_vec_pretty(record).map_err(io::Error::other)?)
    })
}

/// `variants/<id>/` whole or not at all: `fill` writes into a fresh `variants/.<id>.partial/`,
/// which then replaces `variants/<id>/`; on any error the partial directory is removed.
fn fill_variant_dir(out_dir: &Path, id: &str, fill: impl FnOnce(&Path) -> io::Result<()>) -> io::Result<()> {
    let final_dir = variant_dir(out_dir, id);
    let partial = out_dir.join("variants").join(format!(".{id}.partial"));
    let result = (|| {
        if partial.exists() {
            std::fs::remove_dir_all(&partial)?;
        }
        std::fs::create_dir_all(&partial)?;
        fill(&partial)?;
        if final_dir.exists() {
            std::fs::remove_dir_all(&final_dir)?;
        }
        std::fs::rename(&partial, &final_dir)
    })();
    if result.is_err() {
        let _ = std::fs::remove_dir_all(&partial);
    }
    result
}

/// Removes `variants/.<id>.partial/` left by a run that was killed outright.
fn remove_partial_dirs(variants_dir: &Path) {
    if let Ok(entries) = std::fs::read_dir(variants_dir) {
        for e in entries.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if name.starts_with('.') && name.ends_with(".partial") {
                let _ = std::fs::remove_dir_all(e.path());
            }
        }
    }
}

fn io_error(path: &Path, e: io::Error) -> StudyError {
    StudyError::Input { file: path.display().to_string(), message: format!("cannot write: {e}") }
}

/// Why shards cannot be merged.
#[derive(Debug, thiserror::Error)]
pub enum MergeError {
    #[error("{0}")]
    Read(String),
    #[error("{dir}: a slice of another study (fingerprint {found}, expected {expected} from {first}); merge the slices of one study")]
    OtherStudy { dir: String, found: String, expected: String, first: String },
    #[error("the slices hold {have} of the study's {total} variants; missing: {missing} (run the missing shards, then merge again)")]
    Missing { have: usize, total: usize, missing: String },
    #[error("cannot write the merged study into {dir}: {source}")]
    Write { dir: String, source: io::Error },
}

/// Joins the slices in `dirs` (each a `--shard` run's output directory) into `out_dir`: the
/// variants' directories copied in, then the same study files an unsharded run writes.
pub fn merge(dirs: &[PathBuf], out_dir: &Path) -> Result<StudyManifest, MergeError> {
    let mut manifests = Vec::new();
    for d in dirs {
        let m = read_manifest(d).map_err(|e| MergeError::Read(format!("{e} (is {} the output of `glenosim run --shard`?)", d.display())))?;
        manifests.push((d.clone(), m));
    }
    let Some((first_dir, first)) = manifests.first().cloned() else {
        return Err(MergeError::Read("no directory given to merge".into()));
    };
    let mut by_index: BTreeMap<usize, (PathBuf, VariantRecord)> = BTreeMap::new();
    for (d, m) in &manifests {
        if m.fingerprint != first.fingerprint || m.variants_total != first.variants_total {
            return Err(MergeError::OtherStudy {
                dir: d.display().to_string(),
                found: m.fingerprint.clone(),
                expected: first.fingerprint.clone(),
                first: first_dir.display().to_string(),
            });
        }
        for r in &m.variants {
            by_index.entry(r.index).or_insert_with(|| (d.clone(), r.clone()));
        }
    }
    let missing: Vec<String> = (0..first.variants_total).filter(|i| !by_index.contains_key(i)).map(|i| format!("v{:03}", i + 1)).collect();
    if !missing.is_empty() {
        return Err(MergeError::Missing { have: by_index.len(), total: first.variants_total, missing: missing.join(", ") });
    }
    let write_err = |source: io::Error| MergeError::Write { dir: out_dir.display().to_string(), source };
    std::fs::create_dir_all(out_dir.join("variants")).map_err(write_err)?;
    for (src_root, record) in by_index.values() {
        let src = variant_dir(src_root, &record.id);
        let dst = variant_dir(out_dir, &record.id);
        if same_dir(&src, &dst) {
            continue;
        }
        let copied = fill_variant_dir(out_dir, &record.id, |partial| copy_dir(&src, partial));
        copied.map_err(|e| MergeError::Write { dir: out_dir.display().to_string(), source: io::Error::new(e.kind(), format!("{}: {e}", src.display())) })?;
    }
    let manifest = StudyManifest { shard: None, variants: by_index.into_values().map(|(_, r)| r).collect(), profile: None, ..first };
    crate::output::study::write_study_outputs(out_dir, &manifest).map_err(write_err)?;
    Ok(manifest)
}

fn same_dir(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(x), Ok(y)) => x == y,
        _ => false,
    }
}

fn copy_dir(src: &Path, dst: &Path) -> io::Result<()> {
    std::fs::create_dir_all(dst)?;
    for entry in std::fs::read_dir(src)? {
        let entry = entry?;
        let target = dst.join(entry.file_name());
        if entry.file_type()?.is_dir() {
            copy_dir(&entry.path(), &target)?;
        } else {
            std::fs::copy(entry.path(), &target)?;
        }
    }
    Ok(())
}
