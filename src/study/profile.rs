//! Where a sweep's time went: the per-pose profiles ([`PoseProfile`]) summed per phase, with
//! the implant's preparation, so that a user sees why a study is slow (README, "Reading the
//! profile"). A sweep's three phases (the foundation passes, the compliance prebuild, the exact
//! poses in their chains) each run on all threads and are timed by their wall time, so they add up
//! to `sweep_s`. A pose's own times are wall time on the thread that solved it; their sums
//! (`totals`) are disjoint, `other_s` is what the poses spent outside them (muscle paths,
//! assembly, the record of each pose), and with more than one thread chains run side by side, so
//! the sums may exceed `poses_s`.

use serde::{Deserialize, Serialize};

use super::abduction::{PoseResult, PoseStatus};
use super::PhaseTimes;
use crate::solve::pose::PoseProfile;

/// The profile of one abduction sweep (all methods): `summary.json` → `profile`, and each
/// variant's `variant.json` in a study.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SweepProfile {
    /// Mesh generation, assembly and sparse Cholesky of the implant, s (shared by the
    /// variants of a study that use the same mesh: each reports the whole).
    pub mesh_s: f64,
    pub assembly_s: f64,
    pub factorisation_s: f64,
    /// The sweep's wall time, s.
    pub sweep_s: f64,
    pub poses: usize,
    pub converged: usize,
    /// Poses stopped by the rim check before any Newton iteration.
    pub beyond_rim: usize,
    /// The foundation predictor's passes over every pose of every method before the exact poses
    /// (docs/MODEL.md §9, Predictor): the phase's wall time, s, and evaluations (each a sharing QP
    /// and a foundation contact, no compliance).
    #[serde(default)]
    pub predictor_s: f64,
    #[serde(default)]
    pub predictor_evaluations: usize,
    /// Compliance built before the exact poses among the surface nodes each predicted patch presses
    /// (and their 1-rings), every method's patches in one phase, s, blocks forward-solved and
    /// tiles: a phase of its own, in no pose's time.
    #[serde(default)]
    pub prebuild_s: f64,
    #[serde(default)]
    pub prebuild_blocks: usize,
    #[serde(default)]
    pub prebuild_tiles: usize,
    /// Wall time of the exact poses' phase (every method's chains), s.
    #[serde(default)]
    pub poses_s: f64,
    /// Sum over poses of each phase (see [`PoseProfile`]).
    pub totals: PoseProfile,
    /// Newton iterations and line-search halvings over all poses.
    pub newton_iterations: usize,
    pub line_search_cuts: usize,
    /// Poses that converged only on the retry from the restart.
    pub restarted: usize,
    /// What the poses spent outside the phases of `totals` (their wall times minus those phases), s.
    pub other_s: f64,
    /// Median and largest wall time of a converged pose, largest of any pose, s.
    pub median_converged_pose_s: f64,
    pub max_converged_pose_s: f64,
    pub max_pose_s: f64,
    /// The slowest pose: "method elevation° (status)"; a motion's frame by its time, "method t s, elevation° (status)".
    pub slowest_pose: String,
}

impl SweepProfile {
    /// The profile of `poses`, solved in `sweep_s` on an implant prepared in `times`, with the
    /// sweep's phases in `phases` (foundation passes, compliance prebuild, poses).
    pub fn new(poses: &[PoseResult], times: &PhaseTimes, sweep_s: f64, phases: &SweepPhases) -> Self {
        let mut totals = PoseProfile::default();
        for p in poses {
            totals.add(&p.profile);
        }
        let mut converged_s: Vec<f64> =
            poses.iter().filter(|p| p.status == PoseStatus::Converged).map(|p| p.profile.wall_s).collect();
        converged_s.sort_by(f64::total_cmp);
        let slowest = poses.iter().max_by(|a, b| a.profile.wall_s.total_cmp(&b.profile.wall_s));
        Self {
            mesh_s: times.mesh_s,
            assembly_s: times.assembly_s,
            factorisation_s: times.factorisation_s,
            sweep_s,
            predictor_s: phases.predictor_s,
            predictor_evaluations: phases.predictor_evaluations,
            prebuild_s: phases.prebuild_s,
            prebuild_blocks: phases.prebuild_blocks,
            prebuild_tiles: phases.prebuild_tiles,
            poses_s: phases.poses_s,
            poses: poses.len(),
            converged: converged_s.len(),
            beyond_rim: poses.iter().filter(|p| p.status == PoseStatus::BeyondRim).count(),
            totals,
            newton_iterations: poses.iter().map(|p| p.record.iterations).sum(),
            line_search_cuts: poses.iter().map(|p| p.record.line_search_cuts).sum(),
            restarted: poses.iter().filter(|p| p.record.restarted).count(),
            other_s: totals.wall_s - totals.sharing_s - totals.contact_s - totals.compliance_s,
            median_converged_pose_s: median(&converged_s),
            max_converged_pose_s: converged_s.last().copied().unwrap_or(f64::NAN),
            max_pose_s: slowest.map_or(f64::NAN, |p| p.profile.wall_s),
            slowest_pose: slowest
                .map(|p| match p.time_s {
                    Some(t) => format!("{} {t:.2} s, {:.0}° ({})", p.method, p.elevation_deg, p.status.name()),
                    None => format!("{} {}° ({})", p.method, p.elevation_deg, p.status.name()),
                })
                .unwrap_or_default(),
        }
    }

    /// A one-line summary of where the time went (report, command line).
    pub fn describe(&self) -> String {
        format!(
            "sweep {:.1} s over {} poses: predictor {:.1} s ({} evaluations), compliance prebuild {:.1} s ({} blocks, {} tiles), poses {:.1} s: {}, other {:.1} s; {} Newton iterations, {} line-search cuts; median converged pose {:.0} ms, slowest {:.0} ms ({}); factorisation {:.1} s",
            self.sweep_s,
            self.poses,
            self.predictor_s,
            self.predictor_evaluations,
            self.prebuild_s,
            self.prebuild_blocks,
            self.prebuild_tiles,
            self.poses_s,
            self.totals.describe_phases(),
            self.other_s,
            self.newton_iterations,
            self.line_search_cuts,
            1e3 * self.median_converged_pose_s,
            1e3 * self.max_pose_s,
            self.slowest_pose,
            self.factorisation_s
        )
    }
}

/// The wall times of a sweep's phases: before the exact poses, the foundation predictor's
/// passes and the compliance built for the patches they predict; then the exact poses.
#[derive(Debug, Clone, Copy, Default)]
pub struct SweepPhases {
    pub predictor_s: f64,
    /// Wall time of the exact poses, s.
    pub poses_s: f64,
    pub predictor_evaluations: usize,
    pub prebuild_s: f64,
    pub prebuild_blocks: usize,
    pub prebuild_tiles: usize,
}

/// The middle value of sorted `v` (mean of the two middle ones), NaN if empty.
fn median(v: &[f64]) -> f64 {
    match v.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => v[n / 2],
        n => 0.5 * (v[n / 2 - 1] + v[n / 2]),
    }
}

/// The profile of a parametric study (`study.json` → `profile`): the variants' sweep
/// profiles summed, and where the slowest variant and pose were. Each variant's sweep ran on
/// one thread, so with `--jobs N` the sums exceed the study's wall time up to N-fold.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct StudyProfile {
    /// Variants with a profile (failed variants have none).
    pub variants: usize,
    pub poses: usize,
    pub converged: usize,
    pub beyond_rim: usize,
    /// Σ sweep_s and its phases over the variants, s.
    pub sweep_s: f64,
    #[serde(default)]
    pub predictor_s: f64,
    #[serde(default)]
    pub prebuild_s: f64,
    #[serde(default)]
    pub prebuild_blocks: usize,
    #[serde(default)]
    pub prebuild_tiles: usize,
    pub totals: PoseProfile,
    /// The pose phases' wall times summed over variants, s.
    #[serde(default)]
    pub poses_s: f64,
    pub other_s: f64,
    pub newton_iterations: usize,
    pub line_search_cuts: usize,
    /// "id (label): sweep s" of the slowest variant, and its slowest pose.
    pub slowest_variant: String,
    pub slowest_pose: String,
}

impl StudyProfile {
    /// The sum of `profiles`, each with its variant's "id (label)".
    pub fn new<'a>(profiles: impl IntoIterator<Item = (String, &'a SweepProfile)>) -> Self {
        let list: Vec<(String, &SweepProfile)> = profiles.into_iter().collect();
        let count = |f: fn(&SweepProfile) -> usize| list.iter().map(|(_, p)| f(p)).sum::<usize>();
        let seconds = |f: fn(&SweepProfile) -> f64| list.iter().map(|(_, p)| f(p)).sum::<f64>();
        let mut totals = PoseProfile::default();
        list.iter().for_each(|(_, p)| totals.add(&p.totals));
        let mut slowest: Option<&(String, &SweepProfile)> = None;
        for v in &list {
            if slowest.is_none_or(|b| v.1.sweep_s > b.1.sweep_s) {
                slowest = Some(v);
            }
        }
        StudyProfile {
            variants: list.len(),
            poses: count(|p| p.poses),
            converged: count(|p| p.converged),
            beyond_rim: count(|p| p.beyond_rim),
            sweep_s: seconds(|p| p.sweep_s),
            predictor_s: seconds(|p| p.predictor_s),
            prebuild_s: seconds(|p| p.prebuild_s),
            prebuild_blocks: count(|p| p.prebuild_blocks),
            prebuild_tiles: count(|p| p.prebuild_tiles),
            totals,
            poses_s: seconds(|p| p.poses_s),
            other_s: seconds(|p| p.other_s),
            newton_iterations: count(|p| p.newton_iterations),
            line_search_cuts: count(|p| p.line_search_cuts),
            slowest_variant: slowest.map(|(name, p)| format!("{name}: sweep {:.1} s", p.sweep_s)).unwrap_or_default(),
            slowest_pose: slowest.map(|(name, p)| format!("{name}: {} in {:.2} s", p.slowest_pose, p.max_pose_s)).unwrap_or_default(),
        }
    }

    /// A one-line summary (study report).
    pub fn describe(&self) -> String {
        format!(
            "{} variants, {} poses ({} converged, {} beyond the rim), sweeps {:.1} s in all: predictor {:.1} s, compliance prebuild {:.1} s ({} blocks, {} tiles), poses {:.1} s: {}, other {:.1} s; {} Newton iterations, {} line-search cuts; slowest variant {}; slowest pose {}",
            self.variants,
            self.poses,
            self.converged,
            self.beyond_rim,
            self.sweep_s,
            self.predictor_s,
            self.prebuild_s,
            self.prebuild_blocks,
            self.prebuild_tiles,
            self.poses_s,
            self.totals.describe_phases(),
            self.other_s,
            self.newton_iterations,
            self.line_search_cuts,
            self.slowest_variant,
            self.slowest_pose
        )
    }
}
