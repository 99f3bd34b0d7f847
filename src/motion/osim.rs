//! The parts of an OpenSim 4 model file (`.osim`, XML) that the kinematics and the arm's
//! inertia need, read at run time: coordinates (name, range, default, rotational or
//! translational), joints (parent and child offset frames, the spatial transform of a
//! `CustomJoint`, the ellipsoid and winging axis of a `ScapulothoracicJoint`, `WeldJoint`),
//! bodies (mass, centre of mass, inertia), markers and gravity.
//!
//! Units are the file's: metres, radians, kilograms, kg·m². Orientations of offset frames are
//! body-fixed X-Y-Z angles, as the file's own comments say. Only the function types this
//! project's models use in a `TransformAxis` are understood (`LinearFunction`, `Constant`,
//! `MultiplierFunction` of one of those); any other is an error naming the joint and the axis,
//! never a silent zero. Every error names the file and the element (`JointSet/GlenoHumeral/…`).

use std::path::Path;

use nalgebra::{Matrix3, Unit, Vector3};
use roxmltree::{Document, Node};

use super::MotionError;

/// A generalised coordinate of the model.
#[derive(Debug, Clone, PartialEq)]
pub struct Coordinate {
    /// Name as in the file and in `.mot` columns.
    pub name: String,
    /// Joint that owns it.
    pub joint: String,
    /// Rotational (radians) or translational (metres).
    pub motion: CoordinateMotion,
    /// Default value, radians or metres.
    pub default_value: f64,
    /// Allowed range [min, max], radians or metres.
    pub range: [f64; 2],
}

/// How a coordinate moves its joint: OpenSim calls a coordinate translational when it drives a
/// translation axis of its joint, rotational otherwise.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CoordinateMotion {
    /// An angle, radians (degrees in a `.mot` with `inDegrees=yes`).
    Rotational,
    /// A length, metres.
    Translational,
}

/// A body's mass properties, in its own frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Body {
    /// Name (`humerus`, `hand`, …).
    pub name: String,
    /// Mass, kg.
    pub mass_kg: f64,
    /// Centre of mass in the body frame, m.
    pub mass_center_m: Vector3<f64>,
    /// Inertia about the centre of mass in body axes, kg·m² (the file's `xx yy zz xy xz yz`).
    pub inertia_kg_m2: Matrix3<f64>,
}

/// A frame fixed on a body (or on ground): its origin and axes in the body frame.
#[derive(Debug, Clone, PartialEq)]
pub struct OffsetFrame {
    /// Body the frame is fixed to; `ground` for the ground.
    pub body: String,
    /// Origin in the body frame, m.
    pub translation_m: Vector3<f64>,
    /// Body-fixed X-Y-Z angles of the frame's axes in the body frame, rad.
    pub orientation_xyz_rad: Vector3<f64>,
}

/// A scalar function of at most one coordinate, as in a `TransformAxis`.
#[derive(Debug, Clone, PartialEq)]
pub enum AxisFunction {
    /// f(q) = slope·q + intercept.
    Linear { slope: f64, intercept: f64 },
    /// f = value.
    Constant(f64),
    /// f(q) = scale·g(q).
    Multiplier { scale: f64, inner: Box<AxisFunction> },
}

impl AxisFunction {
    /// The value for coordinate value `q` (ignored by constants; `None` when the axis has none).
    pub fn value(&self, q: Option<f64>) -> f64 {
        match self {
            Self::Linear { slope, intercept } => slope * q.unwrap_or(0.0) + intercept,
            Self::Constant(v) => *v,
            Self::Multiplier { scale, inner } => scale * inner.value(q),
        }
    }
}

/// One of the six axes of a `CustomJoint`'s spatial transform.
#[derive(Debug, Clone, PartialEq)]
pub struct TransformAxis {
    /// Index into [`OsimModel::coordinates`] of the coordinate driving it, if any.
    pub coordinate: Option<usize>,
    /// Unit axis, in the frame the rotation sequence has reached (rotations) or in the parent
    /// offset frame (translations).
    pub axis: Unit<Vector3<f64>>,
    /// Amount of rotation (rad) or translation (m) as a function of the coordinate.
    pub function: AxisFunction,
}

/// A `CustomJoint`'s spatial transform: three rotations (a body-fixed sequence), then three
/// translations.
#[derive(Debug, Clone, PartialEq)]
pub struct SpatialTransform {
    /// `rotation1` … `rotation3`.
    pub rotations: [TransformAxis; 3],
    /// `translation1` … `translation3`.
    pub translations: [TransformAxis; 3],
}

/// What a joint does between its parent and child frames.
#[derive(Debug, Clone, PartialEq)]
pub enum JointKind {
    /// `CustomJoint`.
    Custom(Box<SpatialTransform>),
    /// `ScapulothoracicJoint` (Seth et al. 2016): an ellipsoid mobilizer (three coordinates) and
    /// a winging pin (the fourth).
    Scapulothoracic {
        /// Coordinate indices: abduction, elevation, upward rotation, winging.
        coordinates: [usize; 4],
        /// Ellipsoid semi-axes along the parent offset frame's x, y, z, m.
        radii_m: Vector3<f64>,
        /// Winging axis origin (x, y) in the scapula's ellipsoid frame, m.
        winging_origin_m: [f64; 2],
        /// Winging axis direction in that plane, rad.
        winging_direction_rad: f64,
    },
    /// `WeldJoint`: the frames coincide.
    Weld,
}

/// A joint: the child offset frame moves relative to the parent offset frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    /// Name (`GlenoHumeral`, …).
    pub name: String,
    /// Frame on the parent body.
    pub parent: OffsetFrame,
    /// Frame on the child body.
    pub child: OffsetFrame,
    /// The motion between them.
    pub kind: JointKind,
}

/// A marker (bony landmark) fixed on a body.
#[derive(Debug, Clone, PartialEq)]
pub struct Marker {
    /// Name (`aa`, `ts`, …).
    pub name: String,
    /// Body it is fixed to.
    pub body: String,
    /// Location in the body frame, m.
    pub location_m: Vector3<f64>,
}

/// What glenosim reads of an OpenSim model file.
#[derive(Debug, Clone, PartialEq)]
pub struct OsimModel {
    /// The file, as given (for messages).
    pub file: String,
    /// Gravity in ground, m/s².
    pub gravity_m_per_s2: Vector3<f64>,
    /// Coordinates, in the order of the joint set.
    pub coordinates: Vec<Coordinate>,
    /// Bodies, in the order of the body set.
    pub bodies: Vec<Body>,
    /// Joints, in the order of the joint set.
    pub joints: Vec<Joint>,
    /// Markers.
    pub markers: Vec<Marker>,
}

impl OsimModel {
    /// Read and parse a model file.
    pub fn from_file(path: &Path) -> Result<Self, MotionError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|e| MotionError::File { file: file.clone(), message: format!("cannot read the model: {e}") })?;
        Self::parse(&text, &file)
    }

    /// Parse model text; `file` names it in messages.
    pub fn parse(text: &str, file: &str) -> Result<Self, MotionError> {
        let doc = Document::parse(text)
            .map_err(|e| MotionError::File { file: file.into(), message: format!("not an XML model file: {e}") })?;
        let p = Parser { file };
        let model = p.child(doc.root_element(), "Model", "OpenSimDocument")?;
        let gravity_m_per_s2 = p.vec3(p.child(model, "gravity", "Model")?, "Model/gravity")?;
        let bodies = p.bodies(model)?;
        let (joints, coordinates) = p.joints(model)?;
        let markers = p.markers(model)?;
        Ok(Self { file: file.into(), gravity_m_per_s2, coordinates, bodies, joints, markers })
    }

    /// Index of the coordinate called `name`.
    pub fn coordinate_index(&self, name: &str) -> Option<usize> {
        self.coordinates.iter().position(|c| c.name == name)
    }

    /// The body called `name`.
    pub fn body(&self, name: &str) -> Option<&Body> {
        self.bodies.iter().find(|b| b.name == name)
    }

    /// The marker called `name`, or an error naming the file and what it is needed for.
    pub fn marker(&self, name: &str, needed_for: &str) -> Result<&Marker, MotionError> {
        self.markers.iter().find(|m| m.name == name).ok_or_else(|| MotionError::Model {
            file: self.file.clone(),
            element: format!("MarkerSet/{name}"),
            message: format!("no marker `{name}`, needed for {needed_for}"),
        })
    }

    /// The joint whose child frame is on body `child`.
    pub fn joint_to(&self, child: &str) -> Option<&Joint> {
        self.joints.iter().find(|j| j.child.body == child)
    }
}

/// Element-level helpers that turn a missing or malformed element into an error naming it.
struct Parser<'f> {
    file: &'f str,
}

impl Parser<'_> {
    fn err(&self, element: &str, message: impl Into<String>) -> MotionError {
        MotionError::Model { file: self.file.into(), element: element.into(), message: message.into() }
    }

    fn child<'a, 'i>(&self, node: Node<'a, 'i>, tag: &str, at: &str) -> Result<Node<'a, 'i>, MotionError> {
        node.children().find(|n| n.has_tag_name(tag)).ok_or_else(|| self.err(at, format!("has no <{tag}>")))
    }

    fn text<'a>(&self, node: Node<'a, '_>) -> &'a str {
        node.text().unwrap_or("").trim()
    }

    fn numbers(&self, node: Node, at: &str) -> Result<Vec<f64>, MotionError> {
        self.text(node)
            .split_whitespace()
            .map(|s| {
                let v: f64 = s.parse().map_err(|_| self.err(at, format!("`{s}` is not a number")))?;
                if v.is_finite() {
                    Ok(v)
                } else {
                    Err(self.err(at, format!("`{s}` is not finite")))
                }
            })
            .collect()
    }

    fn fixed<const N: usize>(&self, node: Node, at: &str) -> Result<[f64; N], MotionError> {
        let v = self.numbers(node, at)?;
        let n = v.len();
        v.try_into().map_err(|_| self.err(at, format!("needs {N} numbers, has {n}")))
    }

    fn vec3(&self, node: Node, at: &str) -> Result<Vector3<f64>, MotionError> {
        Ok(Vector3::from(self.fixed::<3>(node, at)?))
    }

    fn number_of(&self, node: Node, tag: &str, at: &str) -> Result<f64, MotionError> {
        let [v] = self.fixed::<1>(self.child(node, tag, at)?, &format!("{at}/{tag}"))?;
        Ok(v)
    }

    fn objects<'a, 'i>(&self, model: Node<'a, 'i>, set: &str) -> Result<Vec<Node<'a, 'i>>, MotionError> {
        let s = self.child(model, set, "Model")?;
        Ok(self.child(s, "objects", set)?.children().filter(|n| n.is_element()).collect())
    }

    fn bodies(&self, model: Node) -> Result<Vec<Body>, MotionError> {
        self.objects(model, "BodySet")?
            .into_iter()
            .filter(|n| n.has_tag_name("Body"))
            .map(|b| {
                let name = b.attribute("name").unwrap_or("").to_string();
                let at = format!("BodySet/{name}");
                let [xx, yy, zz, xy, xz, yz] = self.fixed::<6>(self.child(b, "inertia", &at)?, &format!("{at}/inertia"))?;
                Ok(Body {
                    mass_kg: self.number_of(b, "mass", &at)?,
                    mass_center_m: self.vec3(self.child(b, "mass_center", &at)?, &format!("{at}/mass_center"))?,
                    inertia_kg_m2: Matrix3::new(xx, xy, xz, xy, yy, yz, xz, yz, zz),
                    name,
                })
            })
            .collect()
    }

    fn markers(&self, model: Node) -> Result<Vec<Marker>, MotionError> {
        let Some(set) = model.children().find(|n| n.has_tag_name("MarkerSet")) else { return Ok(Vec::new()) };
        let Some(objects) = set.children().find(|n| n.has_tag_name("objects")) else { return Ok(Vec::new()) };
        objects
            .children()
            .filter(|n| n.has_tag_name("Marker"))
            .map(|m| {
                let name = m.attribute("name").unwrap_or("").to_string();
                let at = format!("MarkerSet/{name}");
                let frame = self.text(self.child(m, "socket_parent_frame", &at)?);
                Ok(Marker {
                    body: self.body_of_path(frame, &at)?,
                    location_m: self.vec3(self.child(m, "location", &at)?, &format!("{at}/location"))?,
                    name,
                })
            })
            .collect()
    }

    /// `/bodyset/NAME` → NAME, `/ground` → `ground`.
    fn body_of_path(&self, path: &str, at: &str) -> Result<String, MotionError> {
        if path == "/ground" || path == "ground" {
            return Ok("ground".into());
        }
        match path.strip_prefix("/bodyset/") {
            Some(b) if !b.is_empty() && !b.contains('/') => Ok(b.to_string()),
            _ => Err(self.err(at, format!("frame `{path}` is not a body (`/bodyset/NAME`) or `/ground`"))),
        }
    }

    /// A joint's parent or child frame: one of its own `<frames>` by name, or a body path.
    fn joint_frame(&self, joint: Node, socket: &str, at: &str) -> Result<OffsetFrame, MotionError> {
        let name = self.text(self.child(joint, socket, at)?);
        let own = joint
            .children()
            .find(|n| n.has_tag_name("frames"))
            .and_then(|f| f.children().find(|n| n.has_tag_name("PhysicalOffsetFrame") && n.attribute("name") == Some(name)));
        match own {
            Some(f) => {
                let at = format!("{at}/frames/{name}");
                let orientation = match f.children().find(|n| n.has_tag_name("orientation")) {
                    Some(o) => self.vec3(o, &format!("{at}/orientation"))?,
                    None => Vector3::zeros(),
                };
                Ok(OffsetFrame {
                    body: self.body_of_path(self.text(self.child(f, "socket_parent", &at)?), &at)?,
                    translation_m: self.vec3(self.child(f, "translation", &at)?, &format!("{at}/translation"))?,
                    orientation_xyz_rad: orientation,
                })
            }
            None => Ok(OffsetFrame {
                body: self.body_of_path(name, &format!("{at}/{socket}"))?,
                translation_m: Vector3::zeros(),
                orientation_xyz_rad: Vector3::zeros(),
            }),
        }
    }

    fn joints(&self, model: Node) -> Result<(Vec<Joint>, Vec<Coordinate>), MotionError> {
        let mut joints = Vec::new();
        let mut coordinates = Vec::new();
        for j in self.objects(model, "JointSet")? {
            let name = j.attribute("name").unwrap_or("").to_string();
            let at = format!("JointSet/{name}");
            let parent = self.joint_frame(j, "socket_parent_frame", &at)?;
            let child = self.joint_frame(j, "socket_child_frame", &at)?;
            let first = coordinates.len();
            if let Some(cs) = j.children().find(|n| n.has_tag_name("coordinates")) {
                for c in cs.children().filter(|n| n.has_tag_name("Coordinate")) {
                    let cname = c.attribute("name").unwrap_or("").to_string();
                    let cat = format!("{at}/coordinates/{cname}");
                    let [lo, hi] = self.fixed::<2>(self.child(c, "range", &cat)?, &format!("{cat}/range"))?;
                    if lo > hi {
                        return Err(self.err(&format!("{cat}/range"), format!("minimum {lo} above maximum {hi}")));
                    }
                    coordinates.push(Coordinate {
                        default_value: self.number_of(c, "default_value", &cat)?,
                        name: cname,
                        joint: name.clone(),
                        motion: CoordinateMotion::Rotational,
                        range: [lo, hi],
                    });
                }
            }
            let own: Vec<usize> = (first..coordinates.len()).collect();
            let kind = match j.tag_name().name() {
                "CustomJoint" => self.spatial_transform(j, &at, &mut coordinates, &own)?,
                "ScapulothoracicJoint" => {
                    let coordinates: [usize; 4] = own
                        .clone()
                        .try_into()
                        .map_err(|_| self.err(&at, format!("needs 4 coordinates, has {}", own.len())))?;
                    let [wx, wy] =
                        self.fixed::<2>(self.child(j, "scapula_winging_axis_origin", &at)?, &format!("{at}/scapula_winging_axis_origin"))?;
                    JointKind::Scapulothoracic {
                        coordinates,
                        radii_m: self.vec3(
                            self.child(j, "thoracic_ellipsoid_radii_x_y_z", &at)?,
                            &format!("{at}/thoracic_ellipsoid_radii_x_y_z"),
                        )?,
                        winging_origin_m: [wx, wy],
                        winging_direction_rad: self.number_of(j, "scapula_winging_axis_direction", &at)?,
                    }
                }
                "WeldJoint" => JointKind::Weld,
                other => return Err(self.err(&at, format!("joint type <{other}> is not supported (CustomJoint, ScapulothoracicJoint, WeldJoint)"))),
            };
            joints.push(Joint { name, parent, child, kind });
        }
        Ok((joints, coordinates))
    }

    fn spatial_transform(
        &self,
        joint: Node,
        at: &str,
        coordinates: &mut [Coordinate],
        own: &[usize],
    ) -> Result<JointKind, MotionError> {
        let st = self.child(joint, "SpatialTransform", at)?;
        let axis_of = |tag: &str| -> Result<TransformAxis, MotionError> {
            let aat = format!("{at}/SpatialTransform/{tag}");
            let ta = st
                .children()
                .find(|n| n.has_tag_name("TransformAxis") && n.attribute("name") == Some(tag))
                .ok_or_else(|| self.err(&format!("{at}/SpatialTransform"), format!("has no TransformAxis `{tag}`")))?;
            let names: Vec<&str> = ta
                .children()
                .find(|n| n.has_tag_name("coordinates"))
                .map(|c| self.text(c).split_whitespace().collect())
                .unwrap_or_default();
            let coordinate = match names.as_slice() {
                [] => None,
                [n] => Some(*own.iter().find(|&&i| coordinates[i].name == *n).ok_or_else(|| {
                    self.err(&aat, format!("coordinate `{n}` is not one of the joint's"))
                })?),
                _ => return Err(self.err(&aat, "more than one coordinate on one axis is not supported")),
            };
            let axis = self.vec3(self.child(ta, "axis", &aat)?, &format!("{aat}/axis"))?;
            let axis = Unit::try_new(axis, 1e-12).ok_or_else(|| self.err(&format!("{aat}/axis"), "zero axis"))?;
            let f = ta
                .children()
                .find(|n| n.is_element() && !n.has_tag_name("coordinates") && !n.has_tag_name("axis"))
                .ok_or_else(|| self.err(&aat, "has no function"))?;
            let function = self.function(f, &aat)?;
            if coordinate.is_none() && matches!(function, AxisFunction::Linear { .. }) {
                return Err(self.err(&aat, "a LinearFunction needs a coordinate"));
            }
            Ok(TransformAxis { coordinate, axis, function })
        };
        let rotations = [axis_of("rotation1")?, axis_of("rotation2")?, axis_of("rotation3")?];
        let translations = [axis_of("translation1")?, axis_of("translation2")?, axis_of("translation3")?];
        for t in &translations {
            if let Some(i) = t.coordinate {
                coordinates[i].motion = CoordinateMotion::Translational;
            }
        }
        Ok(JointKind::Custom(Box::new(SpatialTransform { rotations, translations })))
    }

    fn function(&self, f: Node, at: &str) -> Result<AxisFunction, MotionError> {
        let fat = format!("{at}/{}", f.tag_name().name());
        match f.tag_name().name() {
            "LinearFunction" => {
                let [slope, intercept] = self.fixed::<2>(self.child(f, "coefficients", &fat)?, &format!("{fat}/coefficients"))?;
                Ok(AxisFunction::Linear { slope, intercept })
            }
            "Constant" => Ok(AxisFunction::Constant(self.number_of(f, "value", &fat)?)),
            "MultiplierFunction" => {
                let inner_wrap = self.child(f, "function", &fat)?;
                let inner = inner_wrap
                    .children()
                    .find(|n| n.is_element())
                    .ok_or_else(|| self.err(&format!("{fat}/function"), "is empty"))?;
                Ok(AxisFunction::Multiplier {
                    scale: self.number_of(f, "scale", &fat)?,
                    inner: Box::new(self.function(inner, &format!("{fat}/function"))?),
                })
            }
            other => Err(self.err(
                at,
                format!("function <{other}> is not supported (LinearFunction, Constant, MultiplierFunction)"),
            )),
        }
    }
}
