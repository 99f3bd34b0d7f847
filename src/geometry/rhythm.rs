//! Scapular rhythm: the scapula's orientation in the thorax as a function of humerothoracic
//! elevation θ, as three ISB Y-X'-Z'' angles (internal rotation, upward rotation, posterior
//! tilt; right scapula, anatomical signs).
//!
//! Three kinds:
//! - a table (McClure et al. 2001 bone-pin data, shipped as
//!   `data/scapular_rhythm_mcclure2001.csv`, or a user CSV), interpolated with a monotone
//!   piecewise-cubic Hermite spline (PCHIP, Fritsch & Carlson 1980, SIAM J Numer Anal 17:238;
//!   interior slopes by the weighted harmonic mean of neighbouring secants as in Fritsch &
//!   Butland 1984, end slopes = the end interval's secant). It is C¹ (no kinks in the angle
//!   rates, so none in the moment arms) and never overshoots the data. Outside the table:
//!   an error, the end row held, or the end interval's secant continued (`OutsideRange`);
//!   with the secant end slopes the linear continuation is C¹ too.
//! - a constant GH:ST ratio r (Inman et al. 1944: 2): the scapula keeps the rest orientation of
//!   `geometry::frames` and upwardly rotates by θ / (1 + r).
//!
//! The tables are read from CSV files by `input::rhythm_csv` (the McClure table is one of them).

use serde::{Deserialize, Serialize};

use super::frames::{REST_INTERNAL_ROTATION_DEG, REST_POSTERIOR_TILT_DEG, REST_UPWARD_ROTATION_DEG};
use super::GeometryError;

/// Behaviour of a rhythm table outside its elevation range (also the value of the scenario
/// key `outside_range`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OutsideRange {
    /// Refuse: an error names the elevation and the table's range.
    Error,
    /// Keep the first/last row's angles.
    Hold,
    /// Continue the first/last interval's straight line (slope of its two end rows).
    Linear,
}

/// Scapulothoracic angles, degrees (ISB Y-X'-Z'', anatomical signs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScapulaAngles {
    /// + internal rotation (protraction), about the thorax's vertical axis.
    pub internal_rotation_deg: f64,
    /// + upward rotation, about the scapula's anterior axis.
    pub upward_rotation_deg: f64,
    /// + posterior tilt, about the scapula's lateral axis.
    pub posterior_tilt_deg: f64,
}

/// The resting orientation of the MoBL-ARMS scapula (see `geometry::frames`).
pub fn rest_angles() -> ScapulaAngles {
    ScapulaAngles {
        internal_rotation_deg: REST_INTERNAL_ROTATION_DEG,
        upward_rotation_deg: REST_UPWARD_ROTATION_DEG,
        posterior_tilt_deg: REST_POSTERIOR_TILT_DEG,
    }
}

/// One angle of a table: values and PCHIP slopes at the knots.
#[derive(Debug, Clone, PartialEq)]
struct Pchip {
    y: Vec<f64>,
    slope: Vec<f64>,
}

impl Pchip {
    fn new(x: &[f64], y: &[f64]) -> Self {
        let n = x.len();
        let h: Vec<f64> = (0..n - 1).map(|k| x[k + 1] - x[k]).collect();
        let delta: Vec<f64> = (0..n - 1).map(|k| (y[k + 1] - y[k]) / h[k]).collect();
        let mut slope = vec![0.0; n];
        slope[0] = delta[0];
        slope[n - 1] = delta[n - 2];
        for k in 1..n - 1 {
            if delta[k - 1] * delta[k] > 0.0 {
                let w1 = 2.0 * h[k] + h[k - 1];
                let w2 = h[k] + 2.0 * h[k - 1];
                slope[k] = (w1 + w2) / (w1 / delta[k - 1] + w2 / delta[k]);
            }
        }
        Self { y: y.to_vec(), slope }
    }

    /// Value inside interval k (x[k] ≤ t ≤ x[k+1]).
    fn eval_in(&self, x: &[f64], k: usize, t: f64) -> f64 {
        let h = x[k + 1] - x[k];
        let s = (t - x[k]) / h;
        let (s2, s3) = (s * s, s * s * s);
        let h00 = 2.0 * s3 - 3.0 * s2 + 1.0;
        let h10 = s3 - 2.0 * s2 + s;
        let h01 = -2.0 * s3 + 3.0 * s2;
        let h11 = s3 - s2;
        h00 * self.y[k] + h10 * h * self.slope[k] + h01 * self.y[k + 1] + h11 * h * self.slope[k + 1]
    }
}

/// A rhythm table with its interpolants.
#[derive(Debug, Clone, PartialEq)]
pub struct RhythmTable {
    /// Where the table came from (file path or built-in name), for messages.
    pub source: String,
    /// Humerothoracic elevations of the rows, degrees, strictly increasing.
    pub elevation_deg: Vec<f64>,
    /// Behaviour outside [first, last] elevation.
    pub outside_range: OutsideRange,
    /// Key of the scenario setting, for messages.
    pub key: String,
    internal: Pchip,
    upward: Pchip,
    tilt: Pchip,
}

impl RhythmTable {
    fn eval(&self, theta: f64) -> Result<(ScapulaAngles, bool), GeometryError> {
        let x = &self.elevation_deg;
        let n = x.len();
        let (lo, hi) = (x[0], x[n - 1]);
        let tol = 1e-9;
        let extrapolated = theta < lo - tol || theta > hi + tol;
        let f = |p: &Pchip| -> f64 {
            if theta <= lo {
                match self.outside_range {
                    OutsideRange::Linear => p.y[0] + (theta - lo) * p.slope[0],
                    _ => p.y[0],
                }
            } else if theta >= hi {
                match self.outside_range {
                    OutsideRange::Linear => p.y[n - 1] + (theta - hi) * p.slope[n - 1],
                    _ => p.y[n - 1],
                }
            } else {
                let k = x.partition_point(|&v| v <= theta).saturating_sub(1).min(n - 2);
                p.eval_in(x, k, theta)
            }
        };
        if extrapolated && self.outside_range == OutsideRange::Error {
            return Err(GeometryError::OutsideRhythmRange {
                elevation_deg: theta,
                min_deg: lo,
                max_deg: hi,
                table: self.source.clone(),
                key: self.key.clone(),
            });
        }
        Ok((
            ScapulaAngles {
                internal_rotation_deg: f(&self.internal),
                upward_rotation_deg: f(&self.upward),
                posterior_tilt_deg: f(&self.tilt),
            },
            extrapolated,
        ))
    }
}

/// A scapular rhythm.
#[derive(Debug, Clone, PartialEq)]
pub enum ScapularRhythm {
    /// Interpolated table (boxed: it holds the table's vectors).
    Table(Box<RhythmTable>),
    /// Constant GH:ST ratio from the rest orientation.
    Ratio {
        /// Glenohumeral elevation / scapulothoracic upward rotation.
        gh_to_st_ratio: f64,
    },
}

impl ScapularRhythm {
    /// A table of scapula angles against humerothoracic elevation, interpolated by PCHIP.
    /// `elevation_deg` must increase strictly and hold at least two rows, as long as each
    /// angle column (degrees); `source` names the table and `key` its scenario key in messages.
    pub fn table(
        source: &str,
        key: &str,
        elevation_deg: Vec<f64>,
        angles_deg: [&[f64]; 3],
        outside_range: OutsideRange,
    ) -> Result<Self, GeometryError> {
        let bad = |message: String| GeometryError::InvalidValue { key: key.to_string(), message: format!("{source}: {message}") };
        if elevation_deg.len() < 2 {
            return Err(bad("a rhythm table needs at least two rows".into()));
        }
        if elevation_deg.windows(2).any(|w| !(w[1] > w[0])) {
            return Err(bad("the elevations must increase strictly".into()));
        }
        if angles_deg.iter().any(|a| a.len() != elevation_deg.len()) {
            return Err(bad("every angle column needs one value per elevation".into()));
        }
        let [internal, upward, tilt] = angles_deg;
        Ok(ScapularRhythm::Table(Box::new(RhythmTable {
            source: source.to_string(),
            internal: Pchip::new(&elevation_deg, internal),
            upward: Pchip::new(&elevation_deg, upward),
            tilt: Pchip::new(&elevation_deg, tilt),
            elevation_deg,
            outside_range,
            key: key.to_string(),
        })))
    }

    /// A constant GH:ST ratio (> 0).
    pub fn constant_ratio(gh_to_st_ratio: f64) -> Result<Self, GeometryError> {
        if !(gh_to_st_ratio.is_finite() && gh_to_st_ratio > 0.0) {
            return Err(GeometryError::InvalidValue {
                key: "kinematics.rhythm.gh_to_st_ratio".into(),
                message: format!("{gh_to_st_ratio} must be a finite number > 0"),
            });
        }
        Ok(ScapularRhythm::Ratio { gh_to_st_ratio })
    }

    /// Scapula angles at humerothoracic elevation θ (degrees), and whether θ lies outside the
    /// table (extrapolated or held).
    pub fn angles(&self, elevation_deg: f64) -> Result<(ScapulaAngles, bool), GeometryError> {
        if !elevation_deg.is_finite() {
            return Err(GeometryError::InvalidValue {
                key: "kinematics.elevation_deg".into(),
                message: format!("{elevation_deg} is not finite"),
            });
        }
        match self {
            ScapularRhythm::Table(t) => t.eval(elevation_deg),
            ScapularRhythm::Ratio { gh_to_st_ratio } => {
                let mut a = rest_angles();
                a.upward_rotation_deg += elevation_deg / (1.0 + gh_to_st_ratio);
                Ok((a, false))
            }
        }
    }
}

