//! The abduction study: the arm swept through its elevation angles, each force-sharing
//! method over the same poses, every pose solved by `solve::pose` from its neighbour's
//! solution (continuation; from the rigid seat instead when the step is large, `[solver]
//! predictor`), after the fail-fast rim check at the rigid seat (`[solver] fail_fast`,
//! docs/MODEL.md §9), retried once from the seating predictor if it does not converge
//! (the driver's `Retry::OnceFromRestart`). Owns input checks that must pass before any solve (rhythm range,
//! muscle names, EMG columns and coverage), the sweep loop, the status of each pose and the
//! per-pose quantities reported.
//!
//! Reported per pose (glenoid frame for translations and contact, scapula frame for forces):
//! head translation t = Qᵀ(c − c₀) relative to the seated head c₀ (AP = tₓ, SI = t_y,
//! normal = t_z), joint force |F_c| in N and in body weights (a sweep: BW = arm mass / 0.050 · g,
//! the arm being 5.0 % of body mass: Winter 2005, `reference/arm_inertia.csv`; a motion: its
//! `[motion] body_mass_kg` or the estimate from its model's arm, `study::motion`).
//!
//! The head's placement on the humeral cut enters at one place, [`place_head`] (docs/MODEL.md §15);
//! with `[impingement]` each converged pose also reports the humeral component's clearance to the
//! rim and the scapula and the units whose path crosses the scapula ([`PoseImpingement`]).

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

use rayon::prelude::*;

use nalgebra::{Rotation3, Vector3};
use serde::Serialize;

use crate::contact::{foundation_modulus_n_per_mm3, ArticularSurface, ContactSettings, ContactWorkspace, HeadPose, HeadShape, SurfaceCompliance};
use crate::fe::Material;
use crate::geometry::{ArmPose, GlenoidFrame, HumeralCut, Kinematics, GRAVITY_M_PER_S2};
use crate::geometry::frames::scapula_mesh_vertex_from_tsm;
use crate::impingement::{HumeralComponent, ImpingementGeometry, SurfaceClearance};
use crate::input::emg_table::EmgTable;
use crate::input::triangle_surface::TriangleSurface;
use crate::muscle::arm_load::ArmLoads;
use crate::muscle::MuscleUnit;
use crate::scenario::muscles::muscle_units;
use crate::scenario::{EmgFile, LoadedScenario, SurfaceFrame, BUNDLED_EMG_CSV, BUNDLED_SCAPULA_VTP, NO_SCAPULA};
use crate::sharing::settings::{EmgOutsideRange, SharingMethod, SharingSettings};
use crate::sharing::{HertzPatch, ImplantRim, SharingError, StabilityLimit};
use crate::solve::newton::Retry;
use crate::scenario::Predictor;
use crate::solve::pose::{
    foundation_predictor, rigid_seat, rim_check, FailFast, solve_pose, unsolved_record, CoContraction, PoseError, PoseInput, PoseProfile, PoseSharing, LARGE_STEP_MM,
};
use crate::solve::{NewtonControl, NewtonRecord, NewtonSettings};

use super::profile::{SweepPhases, SweepProfile};
use super::{contact_summary, prepare_implant, PhaseTimes, PreparedImplant, StudyError};

/// Fraction of body mass in the whole arm (Winter 2005; `reference/arm_inertia.csv`).
pub const ARM_MASS_FRACTION: f64 = 0.050;

/// How a pose ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PoseStatus {
    Converged,
    /// Newton ran out of iterations; the last iterate is reported with its residual history.
    NotConverged,
    /// No muscle forces within their bounds balance the moment (e.g. too heavy a hand load).
    Infeasible,
    /// The contact or the sharing solver failed for another reason (message given).
    Failed,
    /// The muscle + load resultant points past the rim (the fail-fast check,
    /// `solver.fail_fast`): at the rigidly seated head (no Newton iteration run), or at a
    /// Newton iterate whose contact reaches the rim (the solve stopped there, its last
    /// iterate reported). No equilibrium near.
    BeyondRim,
}

impl PoseStatus {
    /// The status as written in the result files.
    pub fn name(self) -> &'static str {
        match self {
            PoseStatus::Converged => "converged",
            PoseStatus::NotConverged => "not_converged",
            PoseStatus::Infeasible => "infeasible",
            PoseStatus::Failed => "failed",
            PoseStatus::BeyondRim => "beyond_rim",
        }
    }
}

/// The resultant at the rigid seat against the rim, as reported per pose (degrees).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct RimResult {
    /// Angle of the muscle + load resultant from the glenoid's inward normal.
    pub angle_deg: f64,
    /// The rim's angle at the resultant's azimuth.
    pub rim_deg: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct MuscleResult {
    pub name: String,
    pub force_n: f64,
    /// Force on the humerus, scapula frame, N.
    pub force_vector_n: [f64; 3],
    /// Where it acts on the humerus, scapula frame, mm.
    pub application_point_mm: [f64; 3],
    pub moment_arm_mm: [f64; 3],
    pub max_force_n: f64,
    /// Path length at the solved pose, mm.
    pub length_mm: f64,
    pub emg_driven: bool,
    /// Path for drawing (origin … insertion), scapula frame, mm.
    #[serde(skip)]
    pub path_points_mm: Vec<[f64; 3]>,
}

#[derive(Debug, Clone, Serialize)]
pub struct LoadResult {
    pub force_n: [f64; 3],
    pub point_mm: [f64; 3],
}

/// The impingement checks at one pose (`[impingement]`).
#[derive(Debug, Clone, Serialize)]
pub struct PoseImpingement {
    /// Clearance to the glenoid's rim.
    pub rim: SurfaceClearance,
    /// Clearance to the scapula, when a scapula surface is checked.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub scapula: Option<SurfaceClearance>,
    /// Units whose joint-crossing path passes through the scapula.
    pub units_through_scapula: Vec<String>,
}

impl PoseImpingement {
    /// The smaller of the rim's and the scapula's clearance, and which surface it is.
    pub fn nearest(&self) -> (&'static str, SurfaceClearance) {
        match self.scapula {
            Some(s) if s.clearance_mm < self.rim.clearance_mm => ("scapula", s),
            _ => ("glenoid_rim", self.rim),
        }
    }
}

/// One pose of one method.
#[derive(Debug, Clone, Serialize)]
pub struct PoseResult {
    pub method: &'static str,
    /// Time of a motion's frame, s (`None` in a sweep).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub time_s: Option<f64>,
    pub elevation_deg: f64,
    pub glenohumeral_elevation_deg: f64,
    pub status: PoseStatus,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub message: Option<String>,
    pub record: NewtonRecord,
    /// Where the pose's time went.
    pub profile: PoseProfile,
    /// The fail-fast rim check at the rigid seat, when it ran.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rim_check: Option<RimResult>,
    /// Head centre, scapula frame, mm.
    pub head_centre_mm: [f64; 3],
    /// Head translation from its seated position, glenoid frame: [AP, SI, normal], mm.
    pub head_translation_mm: [f64; 3],
    /// Force of the glenoid on the humeral head, scapula frame, N (acts at the head centre).
    pub contact_force_n: [f64; 3],
    pub joint_force_n: f64,
    pub joint_force_bw: f64,
    pub contact_area_mm2: f64,
    pub peak_pressure_mpa: f64,
    /// Centre of pressure on the glenoid, glenoid frame, mm.
    pub centre_of_pressure_mm: [f64; 3],
    pub touches_rim: bool,
    /// A hard stability row (cone or rim facet) is active at the solution: the joint force sits on the
    /// limit, so the head position is held by the constraint, not predicted by the muscles alone.
    pub stability_active: bool,
    /// Angle between the joint force (muscles + loads on the humerus) and the inward glenoid normal, degrees.
    pub joint_force_angle_deg: f64,
    /// The angle the glenoid allows the joint force in its direction, degrees: the cone's half-angle for
    /// `cone`, the rim angle θ_rim − margin for `implant`, the rim angle θ_rim itself for `none`.
    pub allowed_angle_deg: f64,
    /// The humeral component's clearance to the rim and the scapula and the muscle paths through the
    /// scapula (`[impingement]`; converged poses only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub impingement: Option<PoseImpingement>,
    pub muscles: Vec<MuscleResult>,
    pub external_loads: Vec<LoadResult>,
    /// Pure couple of the external loads on the humerus (a motion's inertial moments; zero in a
    /// sweep), scapula frame, N·mm.
    pub external_couple_nmm: [f64; 3],
    /// Contact pressure of every articular node (glenoid mesh node order), MPa, for ParaView.
    #[serde(skip)]
    pub surface_pressure_mpa: Vec<f64>,
    /// Force of the head on the glenoid at each contact node: (mesh node, force in glenoid
    /// axes, N). With the factorised glenoid it gives the displacement field (ParaView).
    #[serde(skip)]
    pub glenoid_node_forces_n: Vec<(usize, [f64; 3])>,
}

/// One pose of a study: the arm's orientation, its time in a motion, and the loads riding on
/// the humerus there (weight and hand load; a motion's inertia).
#[derive(Debug, Clone)]
pub struct StudyPose {
    pub pose: ArmPose,
    /// Time of a motion's frame, s; `None` in a sweep (labelled by elevation).
    pub time_s: Option<f64>,
    pub loads: ArmLoads,
}

/// A finished abduction study.
pub struct AbductionResult {
    pub poses: Vec<PoseResult>,
    pub methods: Vec<&'static str>,
    pub unit_names: Vec<String>,
    pub emg_units: Vec<String>,
    pub body_weight_n: f64,
    /// Where the glenoid sits on the scapula: maps the mesh (glenoid frame) into the scapula
    /// frame of the muscle paths and forces.
    pub frame: GlenoidFrame,
    pub mesh: super::MeshSummary,
    pub times: PhaseTimes,
    pub sweep_s: f64,
    pub compliance_solves: usize,
    pub total_s: f64,
    /// Where the time went, per phase.
    pub profile: SweepProfile,
    /// A measured motion's power and work (`None` for a sweep).
    pub motion: Option<super::motion::MotionResult>,
}

impl AbductionResult {
    pub fn all_converged(&self) -> bool {
        self.poses.iter().all(|p| p.status == PoseStatus::Converged)
    }
}

/// The checked inputs of an abduction study: everything that can be wrong is found here,
/// before the mesh is built or any pose is solved.
pub struct AbductionSetup {
    pub units: Vec<MuscleUnit>,
    pub sharing: SharingSettings,
    /// The study's poses in order: a sweep's elevations or a motion's frames.
    pub poses: Vec<StudyPose>,
    pub frame: GlenoidFrame,
    /// The sweep's kinematics (`[kinematics]`); `None` for a measured motion.
    pub kinematics: Option<Kinematics>,
    /// The measured motion (`[motion]`): times, the arm's dynamics, phases.
    pub motion: Option<super::motion::MotionSetup>,
    /// Body weight for the joint force in BW, N: a sweep's arm mass / [`ARM_MASS_FRACTION`] · g; a
    /// motion's body mass · g (`motion::MotionSetup::body_mass_kg`).
    pub body_weight_n: f64,
    pub emg: Option<EmgTable>,
    /// Minimum activations by unit (the scenario's co-contraction assumptions) and EMG bound factors.
    pub co_contraction: CoContraction,
    /// The same for the EMG method, with `[sharing.emg.min_activation_by_unit]` and the bound factors.
    pub co_contraction_emg: CoContraction,
    pub stability: StabilityLimit,
    pub rim: ImplantRim,
    /// The Hertz patch of the head on the cavity (θ_p(|F|)), for the rim limit's margin and the
    /// fail-fast rim check.
    pub patch: HertzPatch,
    /// The head's shape (a mesh's BVH built once here, for the whole study) and the radius of its
    /// equivalent sphere (seat, wrapping, Hertz patch; docs/MODEL.md §16).
    pub head: HeadShape,
    pub head_radius_mm: f64,
    /// Humerus → scapula at the seated pose (0° elevation of the sweep, a motion's first frame):
    /// the head's axes are the glenoid's there.
    pub seated_humerus_to_scapula: Rotation3<f64>,
    /// The surfaces checked for impingement at every pose (`[impingement]`), built once.
    pub impingement: Option<ImpingementGeometry>,
}

impl AbductionSetup {
    /// The head at `pose`: its axes turned by the glenohumeral rotation since the seated pose,
    /// head → glenoid = Gᵀ H H₀ᵀ G (G glenoid → scapula, H humerus → scapula at the pose, H₀ seated).
    pub fn head_at(&self, pose: &ArmPose) -> HeadPose<'_> {
        let g = self.frame.glenoid_to_scapula;
        let head_to_glenoid = g.inverse() * pose.humerus_to_scapula * self.seated_humerus_to_scapula.inverse() * g;
        HeadPose { shape: &self.head, head_to_glenoid }
    }
}

pub fn setup(loaded: &LoadedScenario) -> Result<AbductionSetup, StudyError> {
    let s = &loaded.scenario;
    let file = loaded.path.display().to_string();
    let units =
        muscle_units(&s.muscles, &s.muscle).map_err(|e| StudyError::Input { file: file.clone(), message: e.to_string() })?;
    let (kinematics, motion, poses, body_weight_n) = match &s.motion {
        None => {
            let kinematics = s
                .kinematics
                .kinematics(&loaded.base_dir())
                .map_err(|e| StudyError::Input { file: file.clone(), message: e.to_string() })?;
            let poses = kinematics
                .poses()
                .map_err(|e| StudyError::Input { file: file.clone(), message: e.to_string() })?
                .into_iter()
                .map(|pose| StudyPose {
                    loads: ArmLoads::weight_and_hand(&pose, kinematics.arm_mass_kg, kinematics.hand_load_n),
                    pose,
                    time_s: None,
                })
                .collect();
            let body_weight_n = kinematics.arm_mass_kg / ARM_MASS_FRACTION * GRAVITY_M_PER_S2;
            (Some(kinematics), None, poses, body_weight_n)
        }
        Some(config) => {
            let (motion, poses) = super::motion::setup(loaded, config, &units)?;
            let body_weight_n = motion.body_mass_kg * GRAVITY_M_PER_S2;
            (None, Some(motion), poses, body_weight_n)
        }
    };
    let offset = s
        .implant
        .head_placement()
        .map_err(|e| StudyError::Input { file: file.clone(), message: e.to_string() })?
        .offset_humerus_mm(&HumeralCut::standard());
    let (units, poses) = place_head(offset, units, poses);
    let frame = GlenoidFrame::new(s.implant.version_deg, s.implant.inclination_deg)
        .map_err(|e| StudyError::Input { file: file.clone(), message: e.to_string() })?;
    let rim = ImplantRim { glenoid_radius_mm: s.implant.glenoid_radius_mm, rim_si_mm: s.implant.rim_si_mm, rim_ap_mm: s.implant.rim_ap_mm };
    let head = super::head_shape(loaded)?;
    let head_radius_mm = head.equivalent_radius_mm();
    let seated_humerus_to_scapula = match &kinematics {
        Some(k) => k.pose(0.0).map(|p| p.humerus_to_scapula).unwrap_or(poses[0].pose.humerus_to_scapula),
        None => poses.first().map_or_else(Rotation3::identity, |p| p.pose.humerus_to_scapula),
    };
    let patch = HertzPatch::new(head_radius_mm, s.implant.glenoid_radius_mm, s.material.young_modulus_mpa, s.material.poisson_ratio);
    let sharing = s.sharing.settings(rim, patch);
    let emg = match sharing.methods.contains(&SharingMethod::Emg) {
        true => {
            // A column of a unit the scenario removes (`[muscles] remove`, a cuff tear) is read and
            // left unused, so one EMG file serves the intact shoulder and its tears; so is every
            // column of the bundled table that names no unit of the study (it is a default).
            let mut names: Vec<&str> =
                units.iter().map(|u| u.name.as_str()).chain(s.muscles.remove.iter().map(String::as_str)).collect();
            let table = match &s.sharing.emg.file {
                EmgFile::Path(path) => EmgTable::read_path(loaded.resolve(path), &names),
                EmgFile::Bundled => {
                    names.extend(BUNDLED_EMG_CSV.lines().find(|l| !l.starts_with('#')).into_iter().flat_map(|h| h.split(',').skip(1)));
                    EmgTable::from_reader(BUNDLED_EMG_CSV.as_bytes(), &s.sharing.emg.file.to_string(), &names)
                }
            }
            .map_err(|e| StudyError::Input { file: file.clone(), message: format!("sharing.emg.file: {e}") })?;
            if sharing.emg.outside_range == EmgOutsideRange::Error {
                let elevations = poses.iter().map(|p: &StudyPose| p.pose.elevation_deg);
                let (from, to) = (elevations.clone().fold(f64::INFINITY, f64::min), elevations.fold(f64::NEG_INFINITY, f64::max));
                table.check_covers(from, to).map_err(|e| StudyError::Input {
                    file: file.clone(),
                    message: format!("sharing.emg.file: {e} (set sharing.emg.outside_range = \"hold\" to hold the end rows)"),
                })?;
            }
            Some(table)
        }
        false => None,
    };
    let sh = &s.sharing;
    // written entries are checked below; defaults name only units of the study
    let emg_by_unit = sh.emg.min_activation_by_unit(&units.iter().map(|u| u.name.as_str()).collect::<Vec<_>>());
    for (key, table) in [("sharing.min_activation_by_unit", &sh.min_activation_by_unit), ("sharing.emg.min_activation_by_unit", &emg_by_unit)] {
        // A unit the scenario itself removes (`[muscles] remove`, a cuff tear) may keep its entry:
        // the default scenario's co-contraction table then serves its tear variants unchanged.
        let removed = |n: &String| s.muscles.remove.iter().any(|r| r == n);
        if let Some(name) = table.keys().find(|n| !units.iter().any(|u| &u.name == *n) && !removed(n)) {
            let names: Vec<&str> = units.iter().map(|u| u.name.as_str()).collect();
            return Err(StudyError::Input {
                file,
                message: format!("{key}.{name}: no muscle unit is called \"{name}\" (units: {})", names.join(", ")),
            });
        }
    }
    // every method: [sharing] min_activation, overridden by unit; the EMG method: the larger of that
    // and [sharing.emg.min_activation_by_unit]
    let general: Vec<f64> =
        units.iter().map(|u| sh.min_activation_by_unit.get(&u.name).copied().unwrap_or(sh.min_activation)).collect();
    let emg_only: Vec<f64> =
        units.iter().zip(&general).map(|(u, &g)| emg_by_unit.get(&u.name).map_or(g, |&e| e.max(g))).collect();
    let none_if_zero = |v: Vec<f64>| if v.iter().all(|&a| a == 0.0) { Vec::new() } else { v };
    let co_contraction = CoContraction { min_activation: none_if_zero(general), emg_bounds_factor: None };
    let co_contraction_emg = CoContraction {
        min_activation: none_if_zero(emg_only),
        emg_bounds_factor: sh.emg.bounds_factor,
    };
    let stability = sharing.stability;
    let impingement = impingement_geometry(loaded, frame, offset)?;
    Ok(AbductionSetup {
        units,
        sharing,
        poses,
        frame,
        kinematics,
        motion,
        body_weight_n,
        emg,
        co_contraction,
        co_contraction_emg,
        stability,
        rim,
        patch,
        head,
        head_radius_mm,
        seated_humerus_to_scapula,
        impingement,
    })
}

/// The one place the head's placement on the humeral cut (`[implant] head_offset_*_mm`) enters:
/// the head centre sits at o from the anatomical centre (humerus frame), the bone stays, so every
/// muscle's humerus-side points and every load point on the arm move by −o against the head
/// centre (and the glenohumeral rotation centre, which is the head centre). Zero offset leaves
/// every unit and load as it was, bit for bit.
fn place_head(offset: Vector3<f64>, units: Vec<MuscleUnit>, poses: Vec<StudyPose>) -> (Vec<MuscleUnit>, Vec<StudyPose>) {
    if offset == Vector3::zeros() {
        return (units, poses);
    }
    let units = units.iter().map(|u| u.with_head_offset(offset)).collect();
    let poses = poses
        .into_iter()
        .map(|p| StudyPose { loads: p.loads.with_head_offset(&p.pose, offset), ..p })
        .collect();
    (units, poses)
}

/// The `[impingement]` surfaces of a study: the humeral component from the implant's dimensions
/// and its placement on the cut, the glenoid's rim, and the scapula (bundled, a user's `.vtp`, or none).
/// A bone file that cannot be read or parsed is an input error naming it.
fn impingement_geometry(loaded: &LoadedScenario, frame: GlenoidFrame, offset: Vector3<f64>) -> Result<Option<ImpingementGeometry>, StudyError> {
    let s = &loaded.scenario;
    let Some(spec) = &s.impingement else { return Ok(None) };
    let file = loaded.path.display().to_string();
    let input = |e: &dyn std::fmt::Display| StudyError::Input { file: file.clone(), message: e.to_string() };
    let im = &s.implant;
    let component =
        HumeralComponent::new(im.head_radius_mm, spec.head_height_mm, spec.neck_radius_mm, spec.neck_length_mm, &HumeralCut::standard(), offset)
            .map_err(|e| input(&e))?;
    let in_glenosim = |surface: TriangleSurface, frame: SurfaceFrame| match frame {
        SurfaceFrame::Glenosim => surface,
        SurfaceFrame::Tsm => TriangleSurface {
            vertices_mm: surface.vertices_mm.iter().map(|&v| scapula_mesh_vertex_from_tsm(Vector3::from(v) / 1000.0).into()).collect(),
            triangles: surface.triangles,
        },
    };
    let (surface, name) = match (spec.scapula.as_str(), loaded.scapula_path()) {
        (NO_SCAPULA, _) => (None, String::new()),
        (_, Some(path)) => {
            let mm_per_unit = if spec.scapula_frame == SurfaceFrame::Tsm { 1000.0 } else { 1.0 };
            let surface = read_bone_surface(&path, mm_per_unit).map_err(|e| input(&format_args!("impingement.scapula: {e}")))?;
            (Some(in_glenosim(surface, spec.scapula_frame)), path.display().to_string())
        }
        _ => {
            let name = "bundled: data/bones/scapula.vtp";
            let surface = TriangleSurface::from_vtp_str(BUNDLED_SCAPULA_VTP, name, 1000.0).map_err(|e| input(&e))?;
            (Some(in_glenosim(surface, SurfaceFrame::Tsm)), name.to_string())
        }
    };
    let rim = (im.glenoid_radius_mm, im.rim_ap_mm, im.rim_si_mm);
    let geometry = ImpingementGeometry::new(component, frame, rim, surface.as_ref().map(|s| (s, name.as_str())))
        .map_err(|e| input(&format_args!("impingement.scapula: {e}")))?;
    Ok(Some(geometry))
}

/// A bone surface file by its extension: `.stl` (ASCII or binary) or `.obj` through the head mesh's
/// reader (`input::stl::read_surface`), anything else as VTK PolyData (`.vtp`); coordinates scaled by
/// `mm_per_unit`.
fn read_bone_surface(path: &std::path::Path, mm_per_unit: f64) -> Result<TriangleSurface, String> {
    let is_stl = path.extension().is_some_and(|e| e.eq_ignore_ascii_case("stl"));
    if !is_stl && !crate::input::stl::is_obj(path) {
        return TriangleSurface::read_vtp(path, mm_per_unit).map_err(|e| e.to_string());
    }
    let surface = crate::input::stl::read_surface(path).map_err(|e| e.to_string())?;
    Ok(TriangleSurface { vertices_mm: surface.vertices_mm.iter().map(|v| v.map(|x| x * mm_per_unit)).collect(), triangles: surface.triangles })
}

/// The clearances of the component at a solved pose and the units whose joint-crossing path (from the
/// last scapula point to the first humerus point: path points `n_scapula − 1 ..= len − n_humerus`)
/// passes through the scapula.
fn pose_impingement(geometry: &ImpingementGeometry, units: &[MuscleUnit], pose: &ArmPose, head_centre_mm: Vector3<f64>, muscles: &[MuscleResult]) -> PoseImpingement {
    let r = &pose.humerus_to_scapula;
    let units_through_scapula = units
        .iter()
        .zip(muscles)
        .filter(|(u, m)| {
            let path: Vec<Vector3<f64>> = m.path_points_mm.iter().map(|&p| Vector3::from(p)).collect();
            let from = u.scapula_points_mm.len().saturating_sub(1);
            let to = path.len().saturating_sub(u.humerus_points_mm.len().saturating_sub(1));
            from < to && geometry.crosses_scapula(&path[from..to])
        })
        .map(|(u, _)| u.name.clone())
        .collect();
    PoseImpingement {
        rim: geometry.rim_clearance(head_centre_mm, r),
        scapula: geometry.scapula_clearance(head_centre_mm, r),
        units_through_scapula,
    }
}

/// The joint force's angle from the inward normal and the angle the glenoid allows in its direction
/// (degrees; see [`PoseResult::allowed_angle_deg`]); `force_glenoid_n` in glenoid axes.
fn angle_against_limit(setup: &AbductionSetup, force_glenoid_n: Vector3<f64>, rim_margin_deg: f64) -> (f64, f64) {
    let (angle, rim_deg) = setup.rim.angle_and_rim_deg(force_glenoid_n.into());
    let allowed = match setup.stability {
        StabilityLimit::None => rim_deg,
        StabilityLimit::Cone { half_angle_deg } => half_angle_deg,
        StabilityLimit::Implant { .. } => rim_deg - rim_margin_deg,
        StabilityLimit::Soft { .. } => rim_deg,
    };
    (angle, allowed)
}

/// What the caller of a sweep can do while it runs: be told of each pose solved (a progress
/// bar), and ask it to stop (Ctrl-C). The default does neither.
#[derive(Clone, Copy, Default)]
pub struct SweepControl<'a> {
    pub on_pose: Option<&'a (dyn Fn() + Sync)>,
    pub cancel: Option<&'a AtomicBool>,
}

impl SweepControl<'_> {
    fn cancelled(&self) -> bool {
        self.cancel.is_some_and(|c| c.load(Ordering::Relaxed))
    }

    fn pose_done(&self) {
        if let Some(f) = self.on_pose {
            f();
        }
    }
}

/// Runs the abduction study of a scenario without `[load]`; returns it with the implant
/// (mesh, factorised glenoid) it was solved on.
pub fn run_abduction_study(loaded: &LoadedScenario, control: SweepControl) -> Result<(AbductionResult, PreparedImplant), StudyError> {
    let checked = setup(loaded)?;
    let prepared = prepare_implant(loaded)?;
    let result = run_abduction_on(loaded, &checked, &prepared, control)?;
    Ok((result, prepared))
}

/// Runs the abduction study on an implant already prepared (shared between variants that
/// have the same mesh and material). Stops with `StudyError::Cancelled` at the next pose or
/// Newton iteration when `control.cancel` is set.
pub fn run_abduction_on(
    loaded: &LoadedScenario,
    setup: &AbductionSetup,
    prepared: &PreparedImplant,
    control: SweepControl,
) -> Result<AbductionResult, StudyError> {
    let t_start = Instant::now();
    let s = &loaded.scenario;
    let mut times = prepared.times.clone();
    let head_radius_mm = setup.head_radius_mm;
    let body_weight_n = setup.body_weight_n;
    let contact_settings = ContactSettings { candidate_margin_mm: s.solver.candidate_margin_mm, ..Default::default() };
    let newton = NewtonSettings {
        max_iterations: s.solver.max_iterations,
        force_tolerance: s.solver.force_tolerance,
        increment_tolerance_mm: s.solver.increment_tolerance_mm,
    };
    let unit_names: Vec<String> = setup.units.iter().map(|u| u.name.clone()).collect();
    let t_sweep = Instant::now();
    // The foundation predictor (needs the layer's thickness: generated implants only) and the
    // compliance of the patches it predicts, each a phase before the exact poses.
    let modulus = (s.solver.predictor == Predictor::Foundation && loaded.mesh_path().is_none()).then(|| {
        let material = Material { young_modulus_mpa: s.material.young_modulus_mpa, poisson_ratio: s.material.poisson_ratio };
        foundation_modulus_n_per_mm3(&material, s.implant.thickness_mm)
    });
    // The sweep in three phases, each on the pool's threads: the methods' foundation passes, in
    // the same chains as the exact poses; one prebuild of the compliance of every patch they
    // predict; then every method's poses in continuation chains ([`Sweep::run_chain`]),
    // each chain on its own view of the order-independent store and its own workspace, joined in
    // method and pose order. What a chain computes does not depend on when or where it runs.
    let sweep = Sweep { loaded, setup, prepared, contact_settings: &contact_settings, newton: &newton, control, unit_names: &unit_names };
    let mut phases = SweepPhases::default();
    let mut compliance = prepared.compliance();
    let predicted = match modulus {
        Some(k) => {
            let t_predict = Instant::now();
            let (predicted, evaluations) = sweep.predict(k)?;
            phases.predictor_s = t_predict.elapsed().as_secs_f64();
            phases.predictor_evaluations = evaluations;
            let t_prebuild = Instant::now();
            let groups: Vec<Vec<usize>> = predicted.iter().flat_map(|per_pose| pressed_with_rings(&prepared.surface, per_pose)).collect();
            compliance.ensure_groups(&groups);
            phases.prebuild_s = t_prebuild.elapsed().as_secs_f64();
            phases.prebuild_blocks = compliance.blocks_built;
            phases.prebuild_tiles = compliance.tiles_built;
            predicted.into_iter().map(Some).collect()
        }
        None => vec![None; setup.sharing.methods.len()],
    };
    let t_poses = Instant::now();
    let (poses, chain_counts) = sweep.run_chains(&predicted)?;
    let mut counts = SurfaceCounts::of(&compliance);
    counts.add(&chain_counts);
    phases.poses_s = t_poses.elapsed().as_secs_f64();
    // The units the EMG method drives (from its first pose).
    let emg_units: Vec<String> = poses
        .iter()
        .find(|p| p.method == SharingMethod::Emg.name())
        .map(|p| p.muscles.iter().filter(|m| m.emg_driven).map(|m| m.name.clone()).collect())
        .unwrap_or_default();
    let sweep_s = t_sweep.elapsed().as_secs_f64();
    times.compliance_s = counts.solve_s;
    times.newton_s = sweep_s - counts.solve_s;
    let compliance_solves = counts.solves;
    let profile = SweepProfile::new(&poses, &prepared.times, sweep_s, &phases);
    let methods: Vec<&'static str> = setup.sharing.methods.iter().map(|m| m.name()).collect();
    let motion = match &setup.motion {
        Some(m) => Some(super::motion::muscle_work(m, &setup.poses, &setup.units, &setup.frame, head_radius_mm, &methods, &poses)?),
        None => None,
    };
    Ok(AbductionResult {
        poses,
        methods,
        unit_names,
        emg_units,
        body_weight_n,
        frame: setup.frame,
        mesh: super::mesh_summary(prepared),
        times,
        sweep_s,
        compliance_solves,
        total_s: t_start.elapsed().as_secs_f64() + prepared.times.mesh_s + prepared.times.assembly_s + prepared.times.factorisation_s,
        profile,
        motion,
    })
}

/// Compliance work views of the store did: unit loads solved and seconds spent.
#[derive(Default)]
struct SurfaceCounts {
    solves: usize,
    solve_s: f64,
}

impl SurfaceCounts {
    fn of(view: &SurfaceCompliance) -> Self {
        Self { solves: view.solves, solve_s: view.solve_s }
    }

    fn add(&mut self, other: &SurfaceCounts) {
        self.solves += other.solves;
        self.solve_s += other.solve_s;
    }
}

/// What every chain of the sweep reads: the study, the implant and the solver settings.
#[derive(Clone, Copy)]
struct Sweep<'a> {
    loaded: &'a LoadedScenario,
    setup: &'a AbductionSetup,
    prepared: &'a PreparedImplant,
    contact_settings: &'a ContactSettings,
    newton: &'a NewtonSettings,
    control: SweepControl<'a>,
    unit_names: &'a [String],
}

/// The foundation's answer at one pose: its head centre (scapula frame) and the surface nodes it
/// presses (none where it did not converge or the rim check stops the pose).
type Prediction = Option<(Vector3<f64>, Vec<usize>)>;

/// Runs `run` on every task on the pool's threads, starting them in the order `order` (indices
/// into `tasks`; each thread takes the next one not yet started), and returns the answers in the
/// order of `tasks`.
fn on_pool_in_order<T: Sync, R: Send>(tasks: &[T], order: &[usize], run: impl Fn(&T) -> R + Sync) -> Vec<R> {
    debug_assert_eq!(order.len(), tasks.len());
    let next = AtomicUsize::new(0);
    let answers: Mutex<Vec<Option<R>>> = Mutex::new((0..tasks.len()).map(|_| None).collect());
    let workers = rayon::current_num_threads().clamp(1, tasks.len().max(1));
    (0..workers).into_par_iter().with_max_len(1).for_each(|_| {
        while let Some(&t) = order.get(next.fetch_add(1, Ordering::Relaxed)) {
            let answer = run(&tasks[t]);
            answers.lock().unwrap_or_else(|poisoned| poisoned.into_inner())[t] = Some(answer);
        }
    });
    answers.into_inner().unwrap_or_else(|poisoned| poisoned.into_inner()).into_iter().map(|a| a.expect("every task ran")).collect()
}

impl Sweep<'_> {
    /// Every method's poses in chains ([`chain_ranges`]) as (method index, poses), a chain
    /// starting at pose p of method m only where `starts_chain(m, p)`.
    fn chains(&self, starts_chain: impl Fn(usize, usize) -> bool) -> Vec<(usize, std::ops::Range<usize>)> {
        let (n, chain_poses) = (self.setup.poses.len(), self.loaded.scenario.solver.chain_poses);
        (0..self.setup.sharing.methods.len())
            .flat_map(|m| chain_ranges(n, chain_poses, |p| starts_chain(m, p)).into_iter().map(move |poses| (m, poses)))
            .collect()
    }

    /// Every method's foundation pass (modulus `k`, N/mm³), in the chains the exact poses are
    /// split into (each pass from the rigid seat), on the pool's threads: per method, per pose the
    /// foundation's answer; and the evaluations they took.
    fn predict(&self, k: f64) -> Result<(Vec<Vec<Prediction>>, usize), StudyError> {
        let (setup, methods) = (self.setup, &self.setup.sharing.methods);
        let passes = self.chains(|_, _| true);
        let in_turn: Vec<usize> = (0..passes.len()).collect();
        let ran = on_pool_in_order(&passes, &in_turn, |(m, poses)| {
            let mut view = self.prepared.compliance();
            predict_method(self.loaded, setup, methods[*m], self.newton, k, self.control, self.unit_names, &mut view, poses.clone())
        });
        let mut predicted: Vec<Vec<Prediction>> = vec![Vec::with_capacity(setup.poses.len()); methods.len()];
        let mut evaluations = 0;
        for ((m, _), pass) in passes.iter().zip(ran) {
            let (per_pose, spent) = pass?;
            evaluations += spent.predictor_evaluations;
            predicted[*m].extend(per_pose);
        }
        Ok((predicted, evaluations))
    }

    /// Every method's exact poses in continuation chains (a chain starting only where the
    /// foundation answered, `predicted` per method), the chains taken by the pool's threads
    /// costliest first; the poses in method and pose order and the chains' compliance work.
    /// A chain's first poses that did not converge from their cold start are then solved again
    /// as the continuation of the chain before them when that one ended on a converged pose, so
    /// that a pose fails in chains only where it fails in one long continuation too.
    fn run_chains(&self, predicted: &[Option<Vec<Prediction>>]) -> Result<(Vec<PoseResult>, SurfaceCounts), StudyError> {
        let (setup, methods) = (self.setup, &self.setup.sharing.methods);
        let chains = self.chains(|m, p| predicted[m].as_ref().is_some_and(|per_pose| per_pose[p].is_some()));
        // A contact solve costs about the square of the nodes it presses: the chains whose predicted
        // patches are largest start first, so that no long chain is left to run alone at the end.
        let cost = |(m, poses): &(usize, std::ops::Range<usize>)| -> usize {
            match &predicted[*m] {
                Some(per_pose) => poses.clone().map(|p| per_pose[p].as_ref().map_or(0, |(_, pressed)| pressed.len().pow(2))).sum(),
                None => poses.len(),
            }
        };
        let mut order: Vec<usize> = (0..chains.len()).collect();
        order.sort_by_key(|&c| std::cmp::Reverse(cost(&chains[c])));
        let ran = on_pool_in_order(&chains, &order, |(m, poses)| {
            self.run_chain(methods[*m], poses.clone(), predicted[*m].as_deref(), ChainState::cold(setup))
        });
        let mut poses = Vec::with_capacity(methods.len() * setup.poses.len());
        let mut counts = SurfaceCounts::default();
        // The end of the chain before (its method, where its next pose would start).
        let mut before: Option<(usize, ChainState)> = None;
        for ((m, range), chain) in chains.iter().zip(ran) {
            let mut chain = chain?;
            let leading_failures = chain.poses.iter().take_while(|p| p.status != PoseStatus::Converged).count();
            if let Some((_, end)) = before.as_ref().filter(|(previous, end)| previous == m && !end.warm.is_empty() && leading_failures > 0) {
                // Those poses were counted done already: the progress bar is not told again.
                let quiet = Sweep { control: SweepControl { on_pose: None, ..self.control }, ..*self };
                let again = quiet.run_chain(methods[*m], range.start..range.start + leading_failures, predicted[*m].as_deref(), end.clone())?;
                counts.add(&again.counts);
                // Kept only if some pose converged this time (else the cold start's results stand).
                if again.poses.iter().any(|p| p.status == PoseStatus::Converged) {
                    for (p, result) in again.poses.into_iter().enumerate() {
                        chain.poses[p] = result;
                    }
                    if leading_failures == chain.poses.len() {
                        chain.end = again.end;
                    }
                }
            }
            poses.extend(chain.poses);
            counts.add(&chain.counts);
            // A chain without a converged pose leaves the one before's end for the next.
            let continues = before.as_ref().filter(|(previous, _)| previous == m).map(|(_, end)| end.clone());
            let end = if chain.end.warm.is_empty() { continues.unwrap_or(chain.end) } else { chain.end };
            before = Some((*m, end));
        }
        Ok((poses, counts))
    }

    /// The poses `range` of `method`'s sweep as one continuation chain: each pose from the last
    /// converged one, the chain's first as a sweep's first (from the seated head, moved to the
    /// foundation's prediction when there is one), on the chain's own view of the compliance store
    /// and its own contact workspace.
    fn run_chain(
        &self,
        method: SharingMethod,
        range: std::ops::Range<usize>,
        predicted: Option<&[Prediction]>,
        from: ChainState,
    ) -> Result<ChainRun, StudyError> {
        let (loaded, setup, prepared, control) = (self.loaded, self.setup, self.prepared, self.control);
        let (contact_settings, newton, unit_names) = (self.contact_settings, self.newton, self.unit_names);
        let s = &loaded.scenario;
        let head_radius_mm = setup.head_radius_mm;
        let body_weight_n = setup.body_weight_n;
        let mut compliance = prepared.compliance();
        // The compliance among the contact nodes, carried from pose to pose (docs: ContactWorkspace).
        let mut workspace = ContactWorkspace::new();
        let mut poses = Vec::new();
        let ChainState { mut start, mut warm, mut patch_deg, mut predicted_at_start } = from;
        for p in range {
            let study_pose = &setup.poses[p];
            let pose = &study_pose.pose;
            if control.cancelled() {
                return Err(StudyError::Cancelled);
            }
            let sharing = pose_sharing(setup, method, pose, unit_names);
            let input = pose_input(loaded, setup, method, study_pose, &sharing, setup.stability.with_patch_deg(patch_deg));
            let t_pose = Instant::now();
            let mut profile = PoseProfile::default();
            // The head seated rigidly along the resultant (sharing only): the start of a pose
            // without a converged neighbour (or of every pose with `predictor = "rigid_seat"`),
            // and where the rim check looks. A sharing that fails here is left to the solve.
            let needs_seat = warm.is_empty()
                || input.rim_check.is_some()
                || matches!(s.solver.predictor, Predictor::RigidSeat | Predictor::Auto | Predictor::Foundation);
            let seat = if needs_seat { rigid_seat(&input, start).ok() } else { None };
            let mut pose_start = start;
            if let Some(seat) = &seat {
                profile.sharing_qps += seat.sharing_qps;
                profile.sharing_s += seat.sharing_s;
                if warm.is_empty() {
                    start = seat.head_centre_mm;
                }
                let large_step = (seat.head_centre_mm - start).norm() > LARGE_STEP_MM;
                if warm.is_empty()
                    || s.solver.predictor == Predictor::RigidSeat
                    || (matches!(s.solver.predictor, Predictor::Auto | Predictor::Foundation) && large_step)
                {
                    pose_start = seat.head_centre_mm;
                }
            }
            // The foundation's answer at this pose: its step since the last converged pose moves
            // that pose's centre (the two models' offset is nearly the same at neighbouring
            // poses), or, without a converged neighbour, it is the start, with the nodes it presses.
            let mut pose_warm = warm.clone();
            let prediction = predicted.and_then(|poses| poses[p].as_ref());
            if let Some((c_predicted, pressed)) = prediction {
                match predicted_at_start {
                    Some(c_before) if !warm.is_empty() => pose_start = start + (c_predicted - c_before),
                    _ => {
                        pose_start = *c_predicted;
                        pose_warm = pressed.clone();
                    }
                }
            }
            let check = match (&seat, &input.rim_check) {
                (Some(seat), Some(f)) => Some(rim_check(&input, seat, &f.rim, f.margin_deg)),
                _ => None,
            };
            let rim_result = check.map(|c| RimResult { angle_deg: c.angle_deg, rim_deg: c.rim_deg });
            if let Some(check) = check.filter(|c| c.beyond_rim()) {
                profile.wall_s = t_pose.elapsed().as_secs_f64();
                let mut result = failed_pose(method.name(), study_pose, PoseStatus::BeyondRim, check.to_string(), &setup.frame, start, head_radius_mm);
                result.profile = profile;
                result.rim_check = rim_result;
                poses.push(result);
                control.pose_done();
                continue;
            }
            let solve_control = NewtonControl { cancel: control.cancel, retry: Retry::OnceFromRestart };
            let outcome =
                solve_pose(&input, &mut compliance, &mut workspace, pose_start, &pose_warm, contact_settings, newton, solve_control, &mut profile);
            profile.wall_s = t_pose.elapsed().as_secs_f64();
            if matches!(outcome, Err(PoseError::Cancelled)) {
                return Err(StudyError::Cancelled);
            }
            let result = match outcome {
                Ok((eval, record)) => {
                    let status = match (record.converged, record.no_equilibrium) {
                        (true, _) => PoseStatus::Converged,
                        (false, true) => PoseStatus::BeyondRim,
                        (false, false) => PoseStatus::NotConverged,
                    };
                    if record.converged {
                        start = eval.head_centre_mm;
                        warm = eval.contact.active.clone();
                        predicted_at_start = prediction.map(|(c, _)| *c);
                        patch_deg = setup.stability.patch_deg_at(eval.contact_force_on_head_n.norm());
                    }
                    let contact = contact_summary(&prepared.surface, &eval.contact);
                    let node_force = super::node_forces(&prepared.surface, &eval.contact);
                    let joint_force = eval.contact_force_on_head_n.norm();
                    // What the glenoid is asked to hold: the muscle + load resultant in the glenoid
                    // frame, its angle from the inward normal against the angle the glenoid allows.
                    let g = setup.frame.vector_to_glenoid(eval.muscle_and_load_resultant_n());
                    let (joint_force_angle_deg, allowed_angle_deg) = angle_against_limit(setup, g, eval.rim_margin_deg);
                    let message = (!record.converged).then(|| {
                        // Shear over compression: beyond the cavity's conformity the head has no
                        // equilibrium (it would dislocate).
                        let shear = (g.x * g.x + g.y * g.y).sqrt();
                        let over = joint_force_angle_deg - allowed_angle_deg;
                        format!(
                            "Newton {} {} iterations ({}); muscles + loads push the head with {:.1} N of shear (AP {:.1}, SI {:.1}) against {:.1} N of compression (shear/compression {:.2}); the joint force lies {:.1}° from the glenoid normal where {} allows {:.1}° in its direction ({}); residual history (N): {:?}",
                            if record.no_equilibrium { "stopped after" } else { "did not converge in" },
                            record.iterations,
                            record.stop_reason.as_deref().unwrap_or("no reason recorded"),
                            shear,
                            g.x,
                            g.y,
                            -g.z,
                            shear / (-g.z).max(1e-12),
                            joint_force_angle_deg,
                            match setup.stability { StabilityLimit::Cone { .. } => "the cone", _ => "the rim" },
                            allowed_angle_deg,
                            if over > 0.0 { format!("{over:.1}° over") } else { format!("{:.1}° inside", -over) },
                            record.residual_history_n
                        )
                    });
                    PoseResult {
                        method: method.name(),
                        time_s: study_pose.time_s,
                        elevation_deg: pose.elevation_deg,
                        glenohumeral_elevation_deg: pose.glenohumeral_elevation_deg,
                        status,
                        message,
                        record,
                        profile,
                        rim_check: rim_result,
                        head_centre_mm: eval.head_centre_mm.into(),
                        head_translation_mm: setup.frame.head_translation_mm(eval.head_centre_mm, head_radius_mm).into(),
                        contact_force_n: eval.contact_force_on_head_n.into(),
                        joint_force_n: joint_force,
                        joint_force_bw: joint_force / body_weight_n,
                        contact_area_mm2: contact.area_mm2,
                        peak_pressure_mpa: contact.peak_pressure_mpa,
                        centre_of_pressure_mm: contact.centre_of_pressure_mm,
                        touches_rim: contact.touches_rim,
                        stability_active: eval.stability_active,
                        joint_force_angle_deg,
                        allowed_angle_deg,
                        impingement: None,
                        muscles: eval
                            .muscles
                            .iter()
                            .enumerate()
                            .map(|(i, m)| MuscleResult {
                                name: m.name.clone(),
                                force_n: eval.forces_n[i],
                                force_vector_n: (m.line_of_action * eval.forces_n[i]).into(),
                                application_point_mm: m.application_point_mm.into(),
                                moment_arm_mm: m.moment_arm_mm.into(),
                                max_force_n: m.max_force_n,
                                length_mm: m.length_mm,
                                emg_driven: eval.sharing.emg_driven.get(i).copied().unwrap_or(false),
                                path_points_mm: m.path_points_mm.iter().map(|p| (*p).into()).collect(),
                            })
                            .collect(),
                        external_loads: eval.external_loads.forces.iter().map(|(f, p)| LoadResult { force_n: (*f).into(), point_mm: (*p).into() }).collect(),
                        external_couple_nmm: eval.external_loads.couple_nmm.into(),
                        surface_pressure_mpa: prepared.surface.patch_pressure_mpa(&node_force),
                        glenoid_node_forces_n: eval.contact.nodal_forces_on_glenoid(&prepared.surface),
                    }
                }
                Err(e) => {
                    let status = match &e {
                        PoseError::Sharing(SharingError::Infeasible { .. }) => PoseStatus::Infeasible,
                        _ => PoseStatus::Failed,
                    };
                    let mut result = failed_pose(method.name(), study_pose, status, e.to_string(), &setup.frame, start, head_radius_mm);
                    result.profile = profile;
                    result.rim_check = rim_result;
                    result
                }
            };
            let mut result = result;
            if let (Some(geometry), PoseStatus::Converged) = (&setup.impingement, result.status) {
                result.impingement = Some(pose_impingement(geometry, &setup.units, pose, result.head_centre_mm.into(), &result.muscles));
            }
            poses.push(result);
            control.pose_done();
        }
        Ok(ChainRun { poses, counts: SurfaceCounts::of(&compliance), end: ChainState { start, warm, patch_deg, predicted_at_start } })
    }
}

/// Where a chain's next pose starts from: the last converged pose's head centre (scapula frame)
/// and contact set (none yet: the seated head, pressed 0.02 mm into the glenoid), the patch-aware
/// rim limit's θ_p there (where the next pose's fixed point starts), and the foundation's head
/// centre at that pose.
#[derive(Clone)]
struct ChainState {
    start: Vector3<f64>,
    warm: Vec<usize>,
    patch_deg: f64,
    predicted_at_start: Option<Vector3<f64>>,
}

impl ChainState {
    fn cold(setup: &AbductionSetup) -> Self {
        let seated = setup.frame.seated_head_centre_mm(setup.head_radius_mm);
        Self { start: seated - setup.frame.normal() * 0.02, warm: Vec::new(), patch_deg: 0.0, predicted_at_start: None }
    }
}

/// One chain's poses, the compliance work of its view of the store, and where it ended.
struct ChainRun {
    poses: Vec<PoseResult>,
    counts: SurfaceCounts,
    end: ChainState,
}

/// Poses per continuation chain of a sweep (`[solver] chain_poses`): the default study's 151 poses
/// in four chains. A chain's first pose costs a few Newton iterations more than a continued one
/// (it starts from the foundation's prediction, 0.01–0.1 mm from the answer, instead of a
/// neighbour's, about 3e-4 mm), so chains much shorter than this spend more than they gain.
pub const CHAIN_POSES: usize = 38;

/// The poses of a sweep of `n` in continuation chains of `chain_poses` each (the last may be
/// shorter), a chain starting only at a pose for which `starts_chain` holds (the foundation
/// predicted it: a cold start needs a start near the answer) and otherwise continuing the chain
/// before; one chain of all when `chain_poses` is 0.
fn chain_ranges(n: usize, chain_poses: usize, starts_chain: impl Fn(usize) -> bool) -> Vec<std::ops::Range<usize>> {
    let length = if chain_poses == 0 { n.max(1) } else { chain_poses };
    let mut chains: Vec<std::ops::Range<usize>> = Vec::new();
    for first in (0..n).step_by(length) {
        let last = (first + length).min(n);
        match chains.last_mut() {
            Some(chain) if !starts_chain(first) => chain.end = last,
            _ => chains.push(first..last),
        }
    }
    chains
}

/// The sharing of `method` at `pose` (the EMG targets at its elevation, held at the table's ends).
fn pose_sharing(setup: &AbductionSetup, method: SharingMethod, pose: &ArmPose, unit_names: &[String]) -> PoseSharing {
    let algorithm = setup.sharing.algorithm;
    match method {
        SharingMethod::Stress => PoseSharing::Stress { algorithm },
        SharingMethod::Emg => {
            let table = setup.emg.as_ref().expect("EMG table read in setup");
            let (lo, hi) = table.elevation_range_deg();
            let angle = pose.elevation_deg.clamp(lo, hi);
            PoseSharing::Emg { algorithm, targets: table.targets(unit_names, angle), untracked: setup.sharing.emg.untracked }
        }
    }
}

/// Everything fixed at one pose of one method.
fn pose_input<'a>(
    loaded: &'a LoadedScenario,
    setup: &'a AbductionSetup,
    method: SharingMethod,
    study_pose: &'a StudyPose,
    sharing: &'a PoseSharing,
    stability: StabilityLimit,
) -> PoseInput<'a> {
    let s = &loaded.scenario;
    // The rim check needs the rim as an ellipse on the cavity sphere: generated implants only.
    let rim = (s.solver.fail_fast && loaded.mesh_path().is_none()).then(|| FailFast {
        rim: setup.rim,
        margin_deg: s.solver.fail_fast_margin_deg,
        patch: setup.patch,
    });
    PoseInput {
        units: &setup.units,
        pose: &study_pose.pose,
        frame: &setup.frame,
        head_radius_mm: setup.head_radius_mm,
        head: setup.head_at(&study_pose.pose),
        glenoid_radius_mm: s.implant.glenoid_radius_mm,
        loads: &study_pose.loads,
        sharing,
        stability,
        co_contraction: if method == SharingMethod::Emg { &setup.co_contraction_emg } else { &setup.co_contraction },
        rim_check: rim,
    }
}

/// The foundation predictor's pass over one method's poses `range`, before any exact solve: per
/// pose, the foundation's head centre (scapula frame) and the surface nodes it presses, or `None`
/// where it did not converge or the rim check stops the pose. Each pose starts from the last
/// predicted one, or from the rigid seat when that is farther than [`LARGE_STEP_MM`] (the `auto`
/// rule); the first from the rigid seat. Returns what it spent too.
#[allow(clippy::too_many_arguments)]
fn predict_method(
    loaded: &LoadedScenario,
    setup: &AbductionSetup,
    method: SharingMethod,
    newton: &NewtonSettings,
    modulus_n_per_mm3: f64,
    control: SweepControl,
    unit_names: &[String],
    compliance: &mut SurfaceCompliance,
    range: std::ops::Range<usize>,
) -> Result<(Vec<Prediction>, PoseProfile), StudyError> {
    let seated = setup.frame.seated_head_centre_mm(setup.head_radius_mm) - setup.frame.normal() * 0.02;
    let mut spent = PoseProfile::default();
    let mut last: Option<Vector3<f64>> = None;
    let mut per_pose = Vec::new();
    for pose in &setup.poses[range] {
        if control.cancelled() {
            return Err(StudyError::Cancelled);
        }
        let sharing = pose_sharing(setup, method, &pose.pose, unit_names);
        // The rim limit's patch margin at θ_p = 0: a start only, the exact solve finds θ_p.
        let input = pose_input(loaded, setup, method, pose, &sharing, setup.stability.with_patch_deg(0.0));
        let from = last.unwrap_or(seated);
        let Ok(seat) = rigid_seat(&input, from) else {
            per_pose.push(None);
            continue;
        };
        spent.sharing_qps += seat.sharing_qps;
        spent.sharing_s += seat.sharing_s;
        if input.rim_check.is_some_and(|f| rim_check(&input, &seat, &f.rim, f.margin_deg).beyond_rim()) {
            per_pose.push(None);
            continue;
        }
        let start = match last {
            Some(c) if (seat.head_centre_mm - c).norm() <= LARGE_STEP_MM => c,
            _ => seat.head_centre_mm,
        };
        let prediction = foundation_predictor(&input, compliance, start, modulus_n_per_mm3, newton, control.cancel, &mut spent);
        if let Some((c, _)) = &prediction {
            last = Some(*c);
        }
        per_pose.push(prediction);
    }
    Ok((per_pose, spent))
}

/// The surface nodes each of a method's predictions presses, with their 1-ring (where the exact
/// patch, a little wider or narrower than the foundation's, reaches): one group per predicted
/// pose, sorted and without repeats, whose compliance among themselves is built before the poses.
fn pressed_with_rings(surface: &ArticularSurface, predicted: &[Prediction]) -> Vec<Vec<usize>> {
    predicted
        .iter()
        .flatten()
        .map(|(_, pressed)| {
            let mut nodes: Vec<usize> =
                pressed.iter().flat_map(|&j| std::iter::once(j).chain(surface.neighbours[j].iter().copied())).collect();
            nodes.sort_unstable();
            nodes.dedup();
            nodes
        })
        .collect()
}

/// A pose without a solution: its status and message, no forces.
fn failed_pose(
    method: &'static str,
    study_pose: &StudyPose,
    status: PoseStatus,
    message: String,
    frame: &GlenoidFrame,
    last_centre: Vector3<f64>,
    head_radius_mm: f64,
) -> PoseResult {
    let pose = &study_pose.pose;
    PoseResult {
        method,
        time_s: study_pose.time_s,
        elevation_deg: pose.elevation_deg,
        glenohumeral_elevation_deg: pose.glenohumeral_elevation_deg,
        status,
        message: Some(message),
        record: unsolved_record(),
        profile: PoseProfile::default(),
        rim_check: None,
        head_centre_mm: last_centre.into(),
        head_translation_mm: frame.head_translation_mm(last_centre, head_radius_mm).into(),
        contact_force_n: [f64::NAN; 3],
        joint_force_n: f64::NAN,
        joint_force_bw: f64::NAN,
        contact_area_mm2: f64::NAN,
        peak_pressure_mpa: f64::NAN,
        centre_of_pressure_mm: [f64::NAN; 3],
        touches_rim: false,
        stability_active: false,
        joint_force_angle_deg: f64::NAN,
        allowed_angle_deg: f64::NAN,
        impingement: None,
        muscles: Vec::new(),
        external_loads: Vec::new(),
        external_couple_nmm: [f64::NAN; 3],
        surface_pressure_mpa: Vec::new(),
        glenoid_node_forces_n: Vec::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::chain_ranges;

    #[test]
    fn chains_cover_every_pose_once_and_start_only_where_allowed() {
        assert_eq!(chain_ranges(151, 38, |_| true), vec![0..38, 38..76, 76..114, 114..151]);
        assert_eq!(chain_ranges(151, 0, |_| true), vec![0..151]);
        assert_eq!(chain_ranges(10, 3, |p| p != 3), vec![0..6, 6..9, 9..10]);
        assert_eq!(chain_ranges(10, 3, |_| false), vec![0..10]);
        assert_eq!(chain_ranges(0, 3, |_| true), Vec::<std::ops::Range<usize>>::new());
    }
}
