//! Body frames: how the MoBL-ARMS frames relate to glenosim's ISB frames, the seated head
//! centre, and the placement of the glenoid implant on the scapula.
//!
//! **glenosim frames** (mm). Scapula frame: ISB axes (Wu et al. 2005) x anterior
//! (perpendicular to the scapular plane), y superior (in the scapular plane), z lateral (along
//! the spine, towards the acromion); origin at the MoBL-ARMS scapula origin (the
//! acromioclavicular joint centre), not at the ISB angulus acromialis, which the MoBL-ARMS file
//! does not give. Humerus frame: the MoBL-ARMS humerus frame (origin at the GH centre, y up
//! the shaft, x anterior, z lateral with the arm hanging in neutral rotation), whose axes are
//! within ~3° of the ISB humerus axes. Humerus points are given relative to the head centre.
//!
//! **MoBL-ARMS scapula frame.** In MoBL-ARMS (Holzbaur et al. 2005 lineage) the scapula body
//! frame is not anatomical: all joint offsets have zero orientation and the shoulder-rhythm
//! couplers put every sternoclavicular/acromioclavicular coordinate at 0 for `shoulder_elv` = 0,
//! so at rest the clavicle, scapula and humerus frames are all parallel to the thorax frame
//! (x anterior, y superior, z right). The ISB scapula axes differ from it by the scapula's rest
//! orientation R_rest in the thorax. The file carries no scapular landmarks (AA, TS, AI), so we
//! take R_rest from the default rhythm: the McClure et al. 2001 bone-pin table continued
//! linearly to 0° of elevation from its first two rows (10.775° and 25°):
//!
//!   internal rotation 34.451°, upward rotation 17.465°, posterior tilt 2.321° (ISB Y-X'-Z'').
//!
//! Then p_glenosim = R_restᵀ · p_MoBL for scapula points, and with the default rhythm the pose
//! at 0° elevation is exactly the MoBL-ARMS rest pose. Check against the data: the directions
//! from the GH centre to the SUPSP, SUBSC and INFSP origin centroids lie 27–48° (mean ~40°)
//! behind the frontal plane, consistent with 34° of internal rotation.
//!
//! **Clavicle points** are attached to the scapula with the MoBL-ARMS rest transform (a pure
//! translation: the scapula origin sits at (−14.33, 20.07, 135.535) mm in the clavicle frame,
//! joint `unrotscap`). Simplification: the acromioclavicular rotations of elevation (a few mm
//! at the anterior deltoid origin) are ignored.
//!
//! **Seated head centre**: the MoBL-ARMS GH centre, (−9.55, −34.0, 9.0) mm in the MoBL-ARMS
//! scapula frame (joint `unrothum`), i.e. R_restᵀ · that = (−14.294, −32.486, −8.278) mm.
//!
//! **Glenoid frame** (the mesh's frame): origin at the centre of the articular surface, z its
//! outward normal (towards the head), y superior, x anterior.
//!
//! *Anatomical default.* The glenoid does not face along the ISB z axis (TS → AA): the angulus
//! acromialis lies posterior and superior to the glenoid, so the fossa faces anterior of TS → AA.
//! The MoBL-ARMS files carry no glenoid fossa (no landmark, joint frame or wrap object on the
//! glenoid; the `Deltoid2` ellipsoid is only a deltoid wrap), so the fossa's orientation relative
//! to the ISB axes is taken from the EPFL shoulder model's generic bone (Herz00g/shouderModel,
//! `INITIALISATION_Dataset/MAIN_INITIALISATION_build_data_bony_landmark.m`, numbers only): its
//! landmarks AA, TS, AI give the ISB scapula frame (Wu et al. 2005), its glenoid centre GC (from
//! `GC_sa` in the Terrier et al. 2014 scapular frame, Bone Joint J 96-B:513) and its GH centre
//! "constructed with no subluxation" (GH = GC + 25.05 mm · normal, consistent with its generic
//! glenoid version −4.28° and inclination +9.77° in that frame) give the normal
//! n = (GH − GC)/|GH − GC| = (0.3110, −0.0582, 0.9486) in ISB axes: 18.15° anterior of TS → AA
//! and 3.34° inferior ([`ANATOMICAL_GLENOID_VERSION_DEG`], [`ANATOMICAL_GLENOID_INCLINATION_DEG`];
//! derivation: `validation/opensim/derive_glenoid_normal.py`). Check: the same bone's TS → GH line
//! points 18.5° anterior and 13.5° inferior, so relative to the glenoid-centre–TS line the normal
//! is 0.4° retroverted and 10° superiorly inclined, in the range of Churchill et al. 2001 (JSES
//! 10:327; version 1.2° retro, inclination 4.2° superior, SD ~3–4°, relative to the scapular
//! plane and the medial border) and of the EPFL values above. One bone: inter-subject SD of version
//! and inclination is ~4–5°, which the scenario offsets are there to explore.
//!
//! **Thoracoscapular model (TSM) frames** (Seth et al. 2019, as modified by Belli et al. 2023;
//! file `TSM_subject_noWeight.osim`, CC BY 4.0). Its scapula body frame is not anatomical either;
//! the file carries the ISB landmarks as markers on the scapula (`aa`, `ts`, `ai`), so the ISB axes
//! are built from them as Wu et al. 2005 define them: z from TS to AA, x perpendicular to the plane
//! (AI, AA, TS) pointing forward, y = z × x (upward). Their directions in the TSM scapula frame
//! are the columns of R_tsm ([`tsm_isb_scapula_axes`]). A TSM scapula point p goes to glenosim as
//! p_glenosim = R_tsmᵀ (p − g_tsm) + c₀, with g_tsm the TSM GH centre (joint `GlenoHumeral` offset
//! in the scapula) and c₀ the seated head centre ([`reference_head_centre_mm`]): the two models' GH
//! centres coincide, so the implant head and glenoid sit where they sit for every unit set. The TSM
//! humerus frame has its origin at the GH centre (marker `HumHead_Center` = 0) and axes within 2.8°
//! of its own ISB humerus axes (from `EpL`, `EpM`); the MoBL-ARMS humerus frame glenosim uses is
//! within ~3° of ISB too, so TSM humerus points are used as they are.
//!
//! *Offsets.* `implant.version_deg` and `implant.inclination_deg` are offsets from the anatomical
//! orientation, applied in the anatomical glenoid frame: R_g = R_anat · R_y(version) ·
//! R_x(−inclination), R_anat = R_y(18.15°) · R_x(3.34°) (columns = glenoid axes in the scapula
//! frame). Version rotates about the anatomical glenoid's superior axis, + = anteversion (the
//! normal turns anterior); inclination then rotates about the new anterior axis, + = superior tilt
//! (the normal turns superior). In anatomical glenoid axes the normal is
//! (sin v cos i, sin i, cos v cos i). The origin is fixed on the bone at g₀ = c₀ − R_ref · n_anat
//! with c₀ the seated head centre (the MoBL-ARMS GH centre) and R_ref = 24 mm (the default head):
//! version and inclination pivot the implant about its articular centre, and a head of radius R
//! seated in it has its centre at g₀ + R · n.

use nalgebra::{Rotation3, Vector3};

use super::rotation::{rot_x, rot_y, scapula_yxz};
use super::GeometryError;

/// Rest internal rotation of the scapula, degrees (McClure 2001 rows 10.775° and 25°,
/// continued linearly to 0°).
pub const REST_INTERNAL_ROTATION_DEG: f64 = 35.0 - 10.775 * (35.725 - 35.0) / (25.0 - 10.775);
/// Rest upward rotation of the scapula, degrees (same rows and rule).
pub const REST_UPWARD_ROTATION_DEG: f64 = 17.825 - 10.775 * (18.3 - 17.825) / (25.0 - 10.775);
/// Rest posterior tilt of the scapula, degrees (same rows and rule).
pub const REST_POSTERIOR_TILT_DEG: f64 = 3.325 - 10.775 * (4.65 - 3.325) / (25.0 - 10.775);

/// MoBL-ARMS GH centre in its scapula frame, mm (joint `unrothum` offset, −0.00955, −0.034, 0.009 m).
pub const MOBL_GH_CENTRE_IN_MOBL_SCAPULA_MM: [f64; 3] = [-9.55, -34.0, 9.0];
/// MoBL-ARMS scapula origin in its clavicle frame, mm (joint `unrotscap` offset).
pub const MOBL_SCAPULA_ORIGIN_IN_MOBL_CLAVICLE_MM: [f64; 3] = [-14.33, 20.07, 135.535];
/// TSM scapula marker `aa` (angulus acromialis), mm in the TSM scapula frame.
pub const TSM_AA_MM: [f64; 3] = [-22.931306390131256, 6.7439046663612546, 22.019005620279336];
/// TSM scapula marker `ts` (trigonum spinae), mm in the TSM scapula frame.
pub const TSM_TS_MM: [f64; 3] = [-72.045817542735952, -2.027704925172178, -85.861845694641711];
/// TSM scapula marker `ai` (angulus inferior), mm in the TSM scapula frame.
pub const TSM_AI_MM: [f64; 3] = [-100.58599675087102, -112.2220202533777, -86.944092274147275];
/// TSM GH centre in its scapula frame, mm (joint `GlenoHumeral`, frame `scapula_offset`).
pub const TSM_GH_CENTRE_IN_TSM_SCAPULA_MM: [f64; 3] = [-8.3245245186914282, -32.770446729409215, 8.5935842954960595];
/// Scale factors with which the TSM draws its `scapula.vtp` in the scapula body frame (x, y, z;
/// `TSM_subject_noWeight.osim`, body `scapula`, `Mesh scapula_geom_1`): the model is scaled to its
/// subject, the generic bone file is not.
pub const TSM_SCAPULA_MESH_SCALE: [f64; 3] = [0.87168297184289567, 0.96379817394240808, 0.95517991512270528];
/// Head radius with which the glenoid's position on the bone is defined, mm (default head).
pub const GLENOID_REFERENCE_HEAD_RADIUS_MM: f64 = 24.0;
/// Anatomical glenoid version in the ISB scapula frame, degrees, + anterior of TS → AA
/// (EPFL generic bone landmarks, see the module comment): atan2(0.31104, 0.94861).
pub const ANATOMICAL_GLENOID_VERSION_DEG: f64 = 18.1537;
/// Anatomical glenoid inclination in the ISB scapula frame, degrees, + superior: asin(−0.05818).
pub const ANATOMICAL_GLENOID_INCLINATION_DEG: f64 = -3.3354;

/// R_anat: the anatomical glenoid axes (columns) in the scapula frame.
pub fn anatomical_glenoid_orientation() -> Rotation3<f64> {
    rot_y(ANATOMICAL_GLENOID_VERSION_DEG) * rot_x(-ANATOMICAL_GLENOID_INCLINATION_DEG)
}

/// R_rest: maps ISB scapula coordinates to MoBL-ARMS scapula (= thorax-parallel) coordinates.
pub fn mobl_rest_scapula_orientation() -> Rotation3<f64> {
    scapula_yxz(REST_INTERNAL_ROTATION_DEG, REST_UPWARD_ROTATION_DEG, REST_POSTERIOR_TILT_DEG)
}

/// A MoBL-ARMS scapula-frame point (mm) in the glenosim scapula frame.
pub fn scapula_point_from_mobl(p_mobl_mm: Vector3<f64>) -> Vector3<f64> {
    mobl_rest_scapula_orientation().inverse() * p_mobl_mm
}

/// A MoBL-ARMS scapula-frame direction in the glenosim scapula frame.
pub fn scapula_vector_from_mobl(v_mobl: Vector3<f64>) -> Vector3<f64> {
    mobl_rest_scapula_orientation().inverse() * v_mobl
}

/// A MoBL-ARMS clavicle-frame point (mm), attached to the scapula in the rest pose, in the
/// glenosim scapula frame.
pub fn clavicle_point_from_mobl(p_mobl_clavicle_mm: Vector3<f64>) -> Vector3<f64> {
    scapula_point_from_mobl(p_mobl_clavicle_mm - Vector3::from(MOBL_SCAPULA_ORIGIN_IN_MOBL_CLAVICLE_MM))
}

/// A MoBL-ARMS clavicle-frame direction in the glenosim scapula frame.
pub fn clavicle_vector_from_mobl(v: Vector3<f64>) -> Vector3<f64> {
    scapula_vector_from_mobl(v)
}

/// R_tsm: the ISB scapula axes (columns) in the TSM scapula frame, from its `aa`, `ts`, `ai`
/// markers (Wu et al. 2005): z = (AA − TS)/|AA − TS|, x ∝ (TS − AI) × (AA − AI), y = z × x.
pub fn tsm_isb_scapula_axes() -> Rotation3<f64> {
    isb_scapula_axes(Vector3::from(TSM_AA_MM), Vector3::from(TSM_TS_MM), Vector3::from(TSM_AI_MM))
}

/// The ISB scapula axes (columns) from the landmarks AA, TS, AI in any frame (Wu et al. 2005):
/// z = (AA − TS)/|AA − TS|, x ∝ (TS − AI) × (AA − AI) (forward), y = z × x (upward).
pub fn isb_scapula_axes(aa: Vector3<f64>, ts: Vector3<f64>, ai: Vector3<f64>) -> Rotation3<f64> {
    let z = (aa - ts).normalize();
    let x = (ts - ai).cross(&(aa - ai)).normalize();
    let y = z.cross(&x);
    Rotation3::from_matrix_unchecked(nalgebra::Matrix3::from_columns(&[x, y, z]))
}

/// A TSM scapula-frame point (mm) in the glenosim scapula frame: R_tsmᵀ (p − g_tsm) + c₀.
pub fn scapula_point_from_tsm(p_tsm_mm: Vector3<f64>) -> Vector3<f64> {
    scapula_vector_from_tsm(p_tsm_mm - Vector3::from(TSM_GH_CENTRE_IN_TSM_SCAPULA_MM)) + reference_head_centre_mm()
}

/// A vertex of the TSM's `scapula.vtp` (metres, the file's coordinates) in the glenosim scapula
/// frame, mm: scaled by [`TSM_SCAPULA_MESH_SCALE`] as the model draws it, then [`scapula_point_from_tsm`].
pub fn scapula_mesh_vertex_from_tsm(v_file_m: Vector3<f64>) -> Vector3<f64> {
    scapula_point_from_tsm(1000.0 * v_file_m.component_mul(&Vector3::from(TSM_SCAPULA_MESH_SCALE)))
}

/// A TSM scapula-frame direction in the glenosim scapula frame.
pub fn scapula_vector_from_tsm(v_tsm: Vector3<f64>) -> Vector3<f64> {
    tsm_isb_scapula_axes().inverse() * v_tsm
}

/// The MoBL-ARMS GH centre in the glenosim scapula frame, mm: where the default head
/// (24 mm) sits in the glenoid at version = inclination = 0.
pub fn reference_head_centre_mm() -> Vector3<f64> {
    scapula_point_from_mobl(Vector3::from(MOBL_GH_CENTRE_IN_MOBL_SCAPULA_MM))
}

/// The glenoid implant's placement on the scapula.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GlenoidFrame {
    /// Version offset from the anatomical orientation, degrees, + anteversion.
    pub version_deg: f64,
    /// Inclination offset from the anatomical orientation, degrees, + superior tilt.
    pub inclination_deg: f64,
    /// Glenoid origin (articular surface centre) in the scapula frame, mm.
    pub origin_mm: Vector3<f64>,
    /// Maps glenoid coordinates to scapula coordinates (columns = glenoid axes).
    pub glenoid_to_scapula: Rotation3<f64>,
}

impl GlenoidFrame {
    /// Place the glenoid with the given version and inclination offsets from the anatomical
    /// orientation (degrees, each within ±60°).
    pub fn new(version_deg: f64, inclination_deg: f64) -> Result<Self, GeometryError> {
        for (key, v) in [("implant.version_deg", version_deg), ("implant.inclination_deg", inclination_deg)] {
            if !v.is_finite() || v.abs() > 60.0 {
                return Err(GeometryError::InvalidValue {
                    key: key.to_string(),
                    message: format!("{v} is not a finite angle within ±60°"),
                });
            }
        }
        let anat = anatomical_glenoid_orientation();
        let origin_mm = reference_head_centre_mm() - GLENOID_REFERENCE_HEAD_RADIUS_MM * (anat * Vector3::z());
        let glenoid_to_scapula = anat * rot_y(version_deg) * rot_x(-inclination_deg);
        Ok(Self { version_deg, inclination_deg, origin_mm, glenoid_to_scapula })
    }

    /// Outward articular normal (towards the head) in the scapula frame.
    pub fn normal(&self) -> Vector3<f64> {
        self.glenoid_to_scapula * Vector3::z()
    }

    /// Centre of a head of radius `head_radius_mm` seated at the bottom of the cavity
    /// (touching the articular centre), scapula frame, mm.
    pub fn seated_head_centre_mm(&self, head_radius_mm: f64) -> Vector3<f64> {
        self.origin_mm + head_radius_mm * self.normal()
    }

    /// A scapula-frame point in glenoid coordinates, mm.
    pub fn point_to_glenoid(&self, p_scapula_mm: Vector3<f64>) -> Vector3<f64> {
        self.glenoid_to_scapula.inverse() * (p_scapula_mm - self.origin_mm)
    }

    /// A glenoid-frame point in scapula coordinates, mm.
    pub fn point_to_scapula(&self, p_glenoid_mm: Vector3<f64>) -> Vector3<f64> {
        self.origin_mm + self.glenoid_to_scapula * p_glenoid_mm
    }

    /// A scapula-frame vector (force, displacement) in glenoid axes.
    pub fn vector_to_glenoid(&self, v_scapula: Vector3<f64>) -> Vector3<f64> {
        self.glenoid_to_scapula.inverse() * v_scapula
    }

    /// Head translation from its seated position, in glenoid axes, mm: (AP + anterior,
    /// SI + superior, along the normal + away from the glenoid; negative = compression).
    pub fn head_translation_mm(&self, head_centre_mm: Vector3<f64>, head_radius_mm: f64) -> Vector3<f64> {
        self.vector_to_glenoid(head_centre_mm - self.seated_head_centre_mm(head_radius_mm))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rest_angles_are_the_mcclure_table_extrapolated_to_zero() {
        assert!((REST_INTERNAL_ROTATION_DEG - 34.450835).abs() < 1e-6);
        assert!((REST_UPWARD_ROTATION_DEG - 17.465202).abs() < 1e-6);
        assert!((REST_POSTERIOR_TILT_DEG - 2.321353).abs() < 1e-6);
    }

    #[test]
    fn reference_head_centre_is_converted_mobl_gh_centre() {
        let c = reference_head_centre_mm();
        assert!((c - Vector3::new(-14.294, -32.486, -8.278)).norm() < 2e-3, "{c}");
        // length is preserved by the conversion
        assert!((c.norm() - Vector3::from(MOBL_GH_CENTRE_IN_MOBL_SCAPULA_MM).norm()).abs() < 1e-12);
    }

    #[test]
    fn anatomical_normal_is_the_epfl_landmark_normal() {
        // n = (GH − GC)/|GH − GC| of the EPFL generic bone in its ISB frame (module comment)
        let n = GlenoidFrame::new(0.0, 0.0).unwrap().normal();
        assert!((n - Vector3::new(0.31104, -0.05818, 0.94861)).norm() < 2e-4, "{n}");
        // faces lateral and anterior of TS → AA, slightly inferior
        assert!(n.z > 0.9 && n.x > 0.3 && n.y < 0.0 && n.y > -0.1);
    }

    #[test]
    fn glenoid_axes_follow_version_and_inclination_signs() {
        let anat = anatomical_glenoid_orientation();
        let g = GlenoidFrame::new(0.0, 0.0).unwrap();
        assert!((g.glenoid_to_scapula.matrix() - anat.matrix()).norm() < 1e-12);
        assert!((g.seated_head_centre_mm(24.0) - reference_head_centre_mm()).norm() < 1e-12);
        // offsets act in the anatomical glenoid frame
        let in_anat = |v: Vector3<f64>| anat.inverse() * v;
        let ante = in_anat(GlenoidFrame::new(10.0, 0.0).unwrap().normal());
        assert!(ante.x > 0.17 && ante.y.abs() < 1e-12);
        let sup = in_anat(GlenoidFrame::new(0.0, 10.0).unwrap().normal());
        assert!(sup.y > 0.17 && sup.x.abs() < 1e-12);
        let g = GlenoidFrame::new(-7.0, 5.0).unwrap();
        let n = in_anat(g.normal());
        let (v, i) = (-7f64.to_radians(), 5f64.to_radians());
        assert!((n - Vector3::new(v.sin() * i.cos(), i.sin(), v.cos() * i.cos())).norm() < 1e-12);
        // the implant pivots about its articular centre: the origin does not move
        assert!((g.origin_mm - GlenoidFrame::new(0.0, 0.0).unwrap().origin_mm).norm() < 1e-12);
        let p = Vector3::new(1.0, 2.0, 3.0);
        assert!((g.point_to_glenoid(g.point_to_scapula(p)) - p).norm() < 1e-12);
        assert!(g.head_translation_mm(g.seated_head_centre_mm(26.0), 26.0).norm() < 1e-12);
    }

    #[test]
    fn tsm_conversion_puts_its_landmarks_on_the_isb_axes() {
        // R_tsm is a proper rotation
        let r = tsm_isb_scapula_axes();
        assert!((r.matrix() * r.matrix().transpose() - nalgebra::Matrix3::identity()).norm() < 1e-12);
        assert!((r.matrix().determinant() - 1.0).abs() < 1e-12);
        // in glenosim axes TS → AA runs along +z, AI lies in the y-z plane below, and the frame faces forward:
        // the definitions of Wu et al. 2005, checked on the converted landmarks
        let (aa, ts, ai) = (
            scapula_point_from_tsm(Vector3::from(TSM_AA_MM)),
            scapula_point_from_tsm(Vector3::from(TSM_TS_MM)),
            scapula_point_from_tsm(Vector3::from(TSM_AI_MM)),
        );
        let za = (aa - ts).normalize();
        assert!((za - Vector3::z()).norm() < 1e-12, "{za}");
        assert!((ai - ts).x.abs() < 1e-9 && (ai - ts).y < -100.0, "{}", ai - ts);
        // the TSM GH centre lands on the seated head centre
        let g = scapula_point_from_tsm(Vector3::from(TSM_GH_CENTRE_IN_TSM_SCAPULA_MM));
        assert!((g - reference_head_centre_mm()).norm() < 1e-12);
        // numbers printed by the OpenSim model (validation/muscle_audit/audit.py, tsm_isb_axes): x column
        assert!((r * Vector3::x() - Vector3::new(0.89309732, -0.22749938, -0.38809948)).norm() < 1e-7);
        // lengths are preserved
        let p = Vector3::new(-42.7, 1.3, -66.1);
        let q = Vector3::new(17.1, -6.3, 9.9);
        assert!(((scapula_point_from_tsm(p) - scapula_point_from_tsm(q)).norm() - (p - q).norm()).abs() < 1e-12);
    }

    #[test]
    fn bad_angles_name_their_key() {
        let e = GlenoidFrame::new(f64::NAN, 0.0).unwrap_err();
        assert!(e.to_string().contains("implant.version_deg"));
        let e = GlenoidFrame::new(0.0, 95.0).unwrap_err();
        assert!(e.to_string().contains("implant.inclination_deg"));
    }
}
