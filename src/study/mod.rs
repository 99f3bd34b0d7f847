//! Studies: what a scenario asks for, run from start to end. Owns the order of the phases
//! (mesh → factorisation → solves → post-processing) and their timings; the mechanics live
//! in `fe`, `contact` and `solve`.
//!
//! The contact study: a force F on the head centre, the head seated at c₀ = (0, 0, R_head)
//! in the glenoid frame (touching the glenoid centre). Post-processing of the converged
//! contact forces λᵢ at the active surface nodes:
//!
//! ```text
//! pᵢ = λᵢ / Aᵢ                           nodal pressure (Aᵢ the tributary area)
//! p̃ᵢ = Σⱼ λⱼ / Σⱼ Aⱼ, j ∈ {i} ∪ ring(i)   patch-averaged pressure: the reported field and peak
//! F_contact = Σ λᵢ nᵢ                    integrated contact force on the glenoid
//! area = Σ_{λᵢ>0} Aᵢ                     contact area
//! x_cop = Σ λᵢ (Xᵢ + uᵢ) / Σ λᵢ          centre of pressure
//! approach = (c − c₀)·F/|F|              head displacement along the load
//! ```

use std::path::PathBuf;
use std::time::Instant;

use nalgebra::Vector3;
use serde::Serialize;

use crate::contact::{ArticularSurface, ComplianceStore, ContactSettings, ContactState, SurfaceCompliance};
use crate::fe::{ElasticBody, FeError, Material};
use crate::mesh::generator::{generate_cap, CapGeometry, MeshControls};
use crate::mesh::quality::QualityReport;
use crate::mesh::{GlenoidMesh, MeshError};
use crate::scenario::{LoadedScenario, ScenarioError};
pub mod abduction;
pub mod motion;
pub mod profile;
pub mod records;

use crate::exit_status::ExitStatus;
use crate::contact::{HeadPose, HeadShape, MeshHead};
use crate::solve::{hertz_approach_mm, solve_head_equilibrium_on, NewtonRecord, NewtonSettings, SolveError};

/// The study's head shape from `[implant]`: the sphere, the ellipsoid, or the mesh read,
/// checked (`input::stl::read_head_mesh`) and given its BVH and patches, once per study.
pub fn head_shape(loaded: &LoadedScenario) -> Result<HeadShape, StudyError> {
    let im = &loaded.scenario.implant;
    if let Some(path) = loaded.head_mesh_path() {
        let input = |message: String| StudyError::Input { file: path.display().to_string(), message };
        let surface = crate::input::stl::read_head_mesh(&path).map_err(|e| input(e.to_string()))?;
        let head = MeshHead::new(&surface.vertices_mm, &surface.triangles).map_err(|e| input(e.to_string()))?;
        return Ok(HeadShape::Mesh(std::sync::Arc::new(head)));
    }
    Ok(match im.head_semi_axes_mm {
        Some(semi_axes_mm) => HeadShape::Ellipsoid { semi_axes_mm },
        None => HeadShape::Sphere { radius_mm: im.head_radius_mm },
    })
}

/// Everything that can stop a study, with the exit code the command line gives it.
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    #[error("{0}")]
    Mesh(#[from] MeshError),
    #[error("{context}: {source}")]
    Fe { context: String, source: FeError },
    #[error("{0}")]
    Solve(#[from] SolveError),
    #[error("the scenario describes no study: add a [load] table (a contact study)")]
    NoStudy { file: PathBuf },
    /// Bad study input found before any solve (rhythm range, muscle names, EMG file, placement).
    #[error("{file}: {message}")]
    Input { file: String, message: String },
    /// Stopped on request (Ctrl-C) before the study finished.
    #[error("stopped on request before the study finished")]
    Cancelled,
}

impl StudyError {
    /// Bad input (scenario, mesh), a failure inside the solver, or stopped on request.
    pub fn exit_status(&self) -> ExitStatus {
        match self {
            StudyError::Scenario(_)
            | StudyError::Mesh(_)
            | StudyError::Fe { .. }
            | StudyError::NoStudy { .. }
            | StudyError::Input { .. } => ExitStatus::BadInput,
            StudyError::Solve(_) => ExitStatus::Internal,
            StudyError::Cancelled => ExitStatus::Stopped,
        }
    }
}

/// Wall time of each phase, s.
#[derive(Debug, Clone, Default, Serialize)]
pub struct PhaseTimes {
    pub mesh_s: f64,
    pub assembly_s: f64,
    pub factorisation_s: f64,
    /// Seconds spent building surface compliance (partial forward solves and tiles).
    pub compliance_s: f64,
    /// Newton iterations on the head, including the contact LCPs (compliance excluded).
    pub newton_s: f64,
    /// Full displacement field for the result files.
    pub post_s: f64,
}

/// The mesh, its factorised stiffness and articular surface: built once per implant.
pub struct PreparedImplant {
    pub mesh: GlenoidMesh,
    pub quality: QualityReport,
    pub body: ElasticBody,
    pub surface: ArticularSurface,
    /// Compliance columns built so far on this glenoid, shared by every solve on it.
    pub compliance: ComplianceStore,
    pub times: PhaseTimes,
}

impl PreparedImplant {
    /// A view of the shared compliance for one solver (it counts its own solves and time).
    pub fn compliance(&self) -> SurfaceCompliance<'_> {
        SurfaceCompliance::new(&self.body, &self.surface, &self.compliance)
    }

    /// Forgets all compliance built so far (benchmarks of a cold start).
    pub fn clear_compliance(&mut self) {
        self.compliance = ComplianceStore::new(&self.surface);
    }
}

/// Generates (or reads) the mesh, checks it, assembles and factorises the glenoid.
pub fn prepare_implant(loaded: &LoadedScenario) -> Result<PreparedImplant, StudyError> {
    let s = &loaded.scenario;
    let t0 = Instant::now();
    let mesh = match loaded.mesh_path() {
        Some(path) => crate::input::gmsh::read_msh(&path)?,
        None => generate_cap(&cap_geometry(loaded), &mesh_controls(loaded))?,
    };
    let quality = crate::mesh::quality::check(&mesh)?;
    let mesh_s = t0.elapsed().as_secs_f64();
    let material = Material { young_modulus_mpa: s.material.young_modulus_mpa, poisson_ratio: s.material.poisson_ratio };
    let body = ElasticBody::new(&mesh, &material).map_err(|source| StudyError::Fe { context: mesh.source.clone(), source })?;
    let surface = ArticularSurface::new(&mesh);
    let compliance = ComplianceStore::new(&surface);
    let times = PhaseTimes {
        mesh_s,
        assembly_s: body.stats.assembly_s,
        factorisation_s: body.stats.factorisation_s,
        ..Default::default()
    };
    Ok(PreparedImplant { mesh, quality, body, surface, compliance, times })
}

pub fn cap_geometry(loaded: &LoadedScenario) -> CapGeometry {
    let im = &loaded.scenario.implant;
    CapGeometry { glenoid_radius_mm: im.glenoid_radius_mm, thickness_mm: im.thickness_mm, rim_si_mm: im.rim_si_mm, rim_ap_mm: im.rim_ap_mm }
}

pub fn mesh_controls(loaded: &LoadedScenario) -> MeshControls {
    let m = &loaded.scenario.mesh;
    MeshControls { contact_size_mm: m.contact_size_mm, fine_radius_mm: m.fine_radius_mm, growth: m.growth, max_size_mm: m.max_size_mm }
}

/// Contact results in the glenoid frame (mm, N, MPa).
#[derive(Debug, Clone, Serialize)]
pub struct ContactSummary {
    pub force_n: [f64; 3],
    pub area_mm2: f64,
    pub peak_pressure_mpa: f64,
    pub approach_mm: f64,
    pub centre_of_pressure_mm: [f64; 3],
    pub active_nodes: usize,
    /// True when the loaded patch reaches the rim (edge loading).
    pub touches_rim: bool,
}

#[derive(Debug, Clone, Serialize)]
pub struct HeadSummary {
    /// Head-centre translation from the seated position (0, 0, R_head), glenoid frame.
    pub translation_mm: [f64; 3],
    pub centre_mm: [f64; 3],
    pub seated_centre_mm: [f64; 3],
}

#[derive(Debug, Clone, Serialize)]
pub struct MeshSummary {
    pub source: String,
    pub nodes: usize,
    pub tets: usize,
    pub articular_faces: usize,
    pub free_dofs: usize,
    pub stiffness_nonzeros: usize,
    pub min_dihedral_deg: f64,
    pub max_aspect_ratio: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct SolverSummary {
    pub newton: NewtonRecord,
    pub final_force_residual_n: f64,
    pub final_increment_mm: f64,
    pub contact_active_set_iterations: usize,
    pub compliance_solves: usize,
    pub times_s: PhaseTimes,
    pub total_s: f64,
}

/// summary.json of a contact study.
#[derive(Debug, Clone, Serialize)]
pub struct ContactStudySummary {
    pub study: &'static str,
    pub scenario: String,
    pub status: &'static str,
    pub applied_force_n: [f64; 3],
    pub contact: ContactSummary,
    pub head: HeadSummary,
    pub mesh: MeshSummary,
    pub solver: SolverSummary,
}

/// A finished contact study: its summary and the fields for ParaView.
pub struct ContactStudyResult {
    pub summary: ContactStudySummary,
    pub converged: bool,
    pub mesh: GlenoidMesh,
    /// Patch-averaged pressure (MPa) and displacement (mm) of every mesh node.
    pub pressure_mpa: Vec<f64>,
    pub displacement_mm: Vec<[f64; 3]>,
}

pub fn mesh_summary(prepared: &PreparedImplant) -> MeshSummary {
    let q = &prepared.quality;
    MeshSummary {
        source: prepared.mesh.source.clone(),
        nodes: q.n_nodes,
        tets: q.n_tets,
        articular_faces: q.n_articular_faces,
        free_dofs: prepared.body.stats.free_dofs,
        stiffness_nonzeros: prepared.body.stats.stiffness_nonzeros,
        min_dihedral_deg: q.min_dihedral_deg,
        max_aspect_ratio: q.max_aspect_ratio,
    }
}

/// Contact force λ of every surface node (zero off the active set).
pub fn node_forces(surface: &ArticularSurface, state: &ContactState) -> Vec<f64> {
    let mut force = vec![0.0; surface.len()];
    for (k, &i) in state.active.iter().enumerate() {
        force[i] = state.node_force_n[k];
    }
    force
}

/// Post-processes a converged contact state into the reported quantities.
pub fn contact_summary(surface: &ArticularSurface, state: &ContactState) -> ContactSummary {
    let peak = surface.patch_pressure_mpa(&node_forces(surface, state)).into_iter().fold(0.0, f64::max);
    let mut area = 0.0;
    let mut moment = Vector3::zeros();
    let mut total = 0.0;
    for (k, &i) in state.active.iter().enumerate() {
        let lambda = state.node_force_n[k];
        area += surface.tributary_area_mm2[i];
        moment += (surface.positions_mm[i] + state.displacement_mm[k]) * lambda;
        total += lambda;
    }
    let cop = if total > 0.0 { moment / total } else { Vector3::zeros() };
    ContactSummary {
        force_n: state.integrated_force_on_glenoid_n().into(),
        area_mm2: area,
        peak_pressure_mpa: peak,
        approach_mm: 0.0,
        centre_of_pressure_mm: cop.into(),
        active_nodes: state.active.len(),
        touches_rim: state.touches_rim,
    }
}

/// Runs the contact study of a scenario that has a `[load]` table.
pub fn run_contact_study(loaded: &LoadedScenario) -> Result<ContactStudyResult, StudyError> {
    let t_start = Instant::now();
    let s = &loaded.scenario;
    let load = s.load.as_ref().ok_or_else(|| StudyError::NoStudy { file: loaded.path.clone() })?;
    let applied = Vector3::from(load.head_force_n);
    let prepared = prepare_implant(loaded)?;
    let mut times = prepared.times.clone();
    let mut compliance = prepared.compliance();
    let shape = head_shape(loaded)?;
    let head = HeadPose { shape: &shape, head_to_glenoid: nalgebra::Rotation3::identity() };
    let radius = shape.equivalent_radius_mm();
    let seated = Vector3::new(0.0, 0.0, radius);
    // First guess: the head where a frictionless sphere-in-sphere joint balances the load.
    // The contact force passes through the head centre and the glenoid's centre of
    // curvature C = (0, 0, R_glenoid), so the head sits on the load line through C,
    // c = C + (R_glenoid − R_head + δ)·F/|F|, with δ half the Hertz (half-space) approach: a
    // thin layer is stiffer than a half-space, and starting shallow lets Newton grow the
    // contact patch instead of building compliance for nodes that end up free.
    let approach_guess = 0.5
        * hertz_approach_mm(applied.norm(), radius, s.implant.glenoid_radius_mm, s.material.young_modulus_mpa, s.material.poisson_ratio);
    let centre_of_curvature = Vector3::new(0.0, 0.0, s.implant.glenoid_radius_mm);
    let guess = centre_of_curvature + applied.normalize() * (s.implant.glenoid_radius_mm - radius + approach_guess);
    let contact_settings = ContactSettings { candidate_margin_mm: s.solver.candidate_margin_mm, ..Default::default() };
    let newton_settings = NewtonSettings {
        max_iterations: s.solver.max_iterations,
        force_tolerance: s.solver.force_tolerance,
        increment_tolerance_mm: s.solver.increment_tolerance_mm,
    };
    let t_newton = Instant::now();
    let (state, record) =
        solve_head_equilibrium_on(&mut compliance, &head, applied, guess, &[], &contact_settings, &newton_settings)?;
    times.compliance_s = compliance.solve_s;
    times.newton_s = t_newton.elapsed().as_secs_f64() - compliance.solve_s;

    let t_post = Instant::now();
    let mut contact = contact_summary(&prepared.surface, &state);
    let translation = state.head_centre_mm - seated;
    contact.approach_mm = translation.dot(&applied.normalize());
    let displacement_mm = prepared.body.displacements_mm(&state.nodal_forces_on_glenoid(&prepared.surface));
    let mut pressure_mpa = vec![0.0; prepared.mesh.nodes_mm.len()];
    let patch = prepared.surface.patch_pressure_mpa(&node_forces(&prepared.surface, &state));
    for (i, &g) in prepared.surface.mesh_nodes.iter().enumerate() {
        pressure_mpa[g] = patch[i];
    }
    times.post_s = t_post.elapsed().as_secs_f64();

    let converged = record.converged;
    let summary = ContactStudySummary {
        study: "contact",
        scenario: loaded.path.display().to_string(),
        status: if converged { "converged" } else { "not_converged" },
        applied_force_n: load.head_force_n,
        contact,
        head: HeadSummary { translation_mm: translation.into(), centre_mm: state.head_centre_mm.into(), seated_centre_mm: seated.into() },
        mesh: mesh_summary(&prepared),
        solver: SolverSummary {
            final_force_residual_n: *record.residual_history_n.last().unwrap_or(&f64::NAN),
            final_increment_mm: *record.increment_history_mm.last().unwrap_or(&f64::NAN),
            newton: record,
            contact_active_set_iterations: state.iterations,
            compliance_solves: compliance.solves,
            times_s: times,
            total_s: t_start.elapsed().as_secs_f64(),
        },
    };
    drop(compliance);
    Ok(ContactStudyResult { summary, converged, mesh: prepared.mesh, pressure_mpa, displacement_mm })
}
