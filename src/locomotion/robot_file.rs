//! Robot files: a small TOML file beside a URDF that says which links and joints form
//! the quadruped's legs, and optionally overrides the gait geometry that is otherwise
//! derived from the URDF.
//!
//! ```toml
//! urdf = "quadruped.urdf"      # path relative to the robot file (or absolute)
//! base_link = "base"
//! [[legs]]                      # exactly four, in the order LF, RF, LH, RH
//! foot_link = "LF_FOOT"
//! joints = ["LF_HAA", "LF_HFE", "LF_KFE"]   # base to foot
//! # ... three more [[legs]]
//! [gait]                        # optional, see GaitOverrides
//! body_height_m = 0.44
//! ```
//!
//! Loading never panics on bad input: every error is a [`RobotFileError`] that names the
//! robot file and the key (or, for URDF errors, the URDF file and the element).

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::wbc::model::{LegDescription, QuadrupedDescription};
use crate::wbc::{Leg, RobotModel, WbcError};

/// Optional overrides of the gait geometry that is otherwise derived from the URDF
/// (hips, leg lengths, foot radius, limits, mass). Every field is optional; `None`
/// means "derive it from the model".
///
/// Frames: W is the world (z up), B the base link's frame. Legs are ordered LF, RF, LH,
/// RH ([`Leg::ALL`]).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GaitOverrides {
    /// Height of the base frame's origin above the mean of the four foot centres while
    /// walking, along world z, m.
    pub body_height_m: Option<f64>,
    /// Nominal foot positions, x-y in the base frame B, m, legs LF, RF, LH, RH.
    pub nominal_feet_B: Option<[[f64; 2]; 4]>,
    /// Length of one step of a foot, along the walking direction (base x), m.
    pub stride_m: Option<f64>,
    /// Height of a swinging foot above the higher of its lift-off and landing points,
    /// world z, m.
    pub swing_clearance_m: Option<f64>,
    /// Height above the expected ground at which a foot starts searching for contact
    /// (touches and landings start from here), world z, m.
    pub search_height_m: Option<f64>,
    /// A landing gives up this far below the height it started from, world z, m.
    pub max_landing_depth_m: Option<f64>,
    /// Radius of the touch pattern around a planned foothold (horizontal, around the
    /// foothold), m.
    pub touch_radius_m: Option<f64>,
    /// Height of the base frame's origin above the mean ground height under the feet when
    /// standing, world z, m.
    pub standing_base_height_m: Option<f64>,
    /// Standing joint angles, rad, legs LF, RF, LH, RH, each base to foot.
    pub standing_q: Option<[f64; 12]>,
}

impl GaitOverrides {
    /// Checks every value that is set: lengths must be finite and positive, positions
    /// and angles finite.
    ///
    /// # Errors
    /// [`RobotFileError::Invalid`] whose `key` is the full key (`gait.body_height_m`,
    /// ...). Its `file` is empty: [`RobotFile::load`] and [`RobotFile::from_toml_str`]
    /// fill it in.
    pub fn validate(&self) -> Result<(), RobotFileError> {
        let lengths = [
            ("gait.body_height_m", self.body_height_m),
            ("gait.stride_m", self.stride_m),
            ("gait.swing_clearance_m", self.swing_clearance_m),
            ("gait.search_height_m", self.search_height_m),
            ("gait.max_landing_depth_m", self.max_landing_depth_m),
            ("gait.touch_radius_m", self.touch_radius_m),
            ("gait.standing_base_height_m", self.standing_base_height_m),
        ];
        for (key, value) in lengths {
            let Some(v) = value else { continue };
            if !v.is_finite() {
                return Err(invalid(Path::new(""), key, format!("{v} is not finite")));
            }
            if v <= 0.0 {
                return Err(invalid(
                    Path::new(""),
                    key,
                    format!("{v} m is not a positive length"),
                ));
            }
        }
        if let Some(feet) = &self.nominal_feet_B
            && !feet.iter().flatten().all(|v| v.is_finite())
        {
            return Err(invalid(
                Path::new(""),
                "gait.nominal_feet_B",
                "a coordinate is not finite".to_string(),
            ));
        }
        if let Some(q) = &self.standing_q
            && !q.iter().all(|v| v.is_finite())
        {
            return Err(invalid(
                Path::new(""),
                "gait.standing_q",
                "an angle is not finite".to_string(),
            ));
        }
        Ok(())
    }
}

/// Errors of loading a robot file. Each names the robot file and the key at fault, or
/// for URDF errors the URDF file and the element.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum RobotFileError {
    /// The robot file could not be read.
    #[error("robot file {}: {message}", .file.display())]
    Io {
        /// The robot file.
        file: PathBuf,
        /// What the operating system reported.
        message: String,
    },
    /// The robot file is not valid TOML or does not have the expected shape (an unknown
    /// key, a value of the wrong type).
    #[error("robot file {}: {message}", .file.display())]
    Parse {
        /// The robot file.
        file: PathBuf,
        /// The TOML parser's message (line, column and key).
        message: String,
    },
    /// A required key is missing.
    #[error("robot file {}: missing key `{key}`", .file.display())]
    MissingKey {
        /// The robot file.
        file: PathBuf,
        /// The key (`urdf`, `base_link`, `legs`, `legs[2].foot_link`, ...).
        key: String,
    },
    /// A key's value is not acceptable (not four legs, a leg without three joints, a bad
    /// gait override).
    #[error("robot file {}: invalid `{key}`: {reason}", .file.display())]
    Invalid {
        /// The robot file (empty when returned by [`GaitOverrides::validate`] alone).
        file: PathBuf,
        /// The key.
        key: String,
        /// What is wrong.
        reason: String,
    },
    /// The URDF the robot file names could not be read, or does not match the file's
    /// description (a missing link or joint, a leg that is not a 3-joint chain, ...).
    #[error("robot file {}: URDF {}: {source}", .file.display(), .urdf.display())]
    Urdf {
        /// The robot file.
        file: PathBuf,
        /// The URDF file, as resolved.
        urdf: PathBuf,
        /// The model loader's error, which names the URDF element (boxed: it is large).
        source: Box<WbcError>,
    },
}

fn invalid(file: &Path, key: &str, reason: String) -> RobotFileError {
    RobotFileError::Invalid {
        file: file.to_path_buf(),
        key: key.to_string(),
        reason,
    }
}

/// A loaded robot file: the resolved URDF path, the description of the legs, and the
/// gait overrides.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotFile {
    /// The robot file (as given to [`RobotFile::load`], or the label given to
    /// [`RobotFile::from_toml_str`]).
    pub path: PathBuf,
    /// The URDF file: the file's `urdf` key, resolved against the robot file's folder
    /// when relative.
    pub urdf_path: PathBuf,
    /// Which links and joints form the base and the legs.
    pub description: QuadrupedDescription,
    /// The `[gait]` table (all `None` when absent).
    pub gait: GaitOverrides,
}

/// The file's shape, with required keys optional so that a missing one is reported by
/// name.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRobotFile {
    urdf: Option<String>,
    base_link: Option<String>,
    legs: Option<Vec<RawLeg>>,
    #[serde(default)]
    gait: GaitOverrides,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLeg {
    foot_link: Option<String>,
    joints: Option<Vec<String>>,
}

impl RobotFile {
    /// Reads and checks a robot file. A relative `urdf` path is resolved against the
    /// folder of `path`. The URDF itself is read by [`RobotFile::model`].
    ///
    /// # Errors
    /// [`RobotFileError::Io`] if the file cannot be read, and the errors of
    /// [`RobotFile::from_toml_str`].
    pub fn load(path: impl AsRef<Path>) -> Result<Self, RobotFileError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|e| RobotFileError::Io {
            file: path.to_path_buf(),
            message: e.to_string(),
        })?;
        let base_dir = path.parent().unwrap_or_else(|| Path::new(""));
        Self::from_toml_str(&text, base_dir, path)
    }

    /// Parses and checks robot-file text. A relative `urdf` path is resolved against
    /// `base_dir`; `file_label` names the file in errors and becomes [`RobotFile::path`].
    ///
    /// # Errors
    /// [`RobotFileError::Parse`] (not TOML, an unknown key, a wrong type),
    /// [`RobotFileError::MissingKey`] (`urdf`, `base_link`, `legs`, a leg's `foot_link`
    /// or `joints`), [`RobotFileError::Invalid`] (an empty name, not exactly 4 legs, a leg
    /// without exactly 3 joints, a bad `[gait]` value).
    pub fn from_toml_str(
        text: &str,
        base_dir: impl AsRef<Path>,
        file_label: impl AsRef<Path>,
    ) -> Result<Self, RobotFileError> {
        let file = file_label.as_ref();
        let raw: RawRobotFile = toml::from_str(text).map_err(|e| RobotFileError::Parse {
            file: file.to_path_buf(),
            message: e.to_string(),
        })?;
        let missing = |key: &str| RobotFileError::MissingKey {
            file: file.to_path_buf(),
            key: key.to_string(),
        };
        let non_empty = |key: &str, value: Option<String>| -> Result<String, RobotFileError> {
            let value = value.ok_or_else(|| missing(key))?;
            if value.trim().is_empty() {
                return Err(invalid(file, key, "must not be empty".to_string()));
            }
            Ok(value)
        };
        let urdf = non_empty("urdf", raw.urdf)?;
        let base_link = non_empty("base_link", raw.base_link)?;
        let raw_legs = raw.legs.ok_or_else(|| missing("legs"))?;
        if raw_legs.len() != 4 {
            return Err(invalid(
                file,
                "legs",
                format!(
                    "{} [[legs]] given, a quadruped needs exactly 4 (LF, RF, LH, RH)",
                    raw_legs.len()
                ),
            ));
        }
        let mut legs = Vec::with_capacity(4);
        for (i, (raw_leg, leg)) in raw_legs.into_iter().zip(Leg::ALL).enumerate() {
            let foot_link = non_empty(&format!("legs[{i}].foot_link"), raw_leg.foot_link)?;
            let key = format!("legs[{i}].joints");
            let joints = raw_leg.joints.ok_or_else(|| missing(&key))?;
            let n = joints.len();
            let joints: [String; 3] = joints.try_into().map_err(|_| {
                invalid(
                    file,
                    &key,
                    format!(
                        "leg {} lists {n} joints, it needs exactly 3 (base to foot)",
                        leg.short_name()
                    ),
                )
            })?;
            if joints.iter().any(|j| j.trim().is_empty()) {
                return Err(invalid(file, &key, "a joint name is empty".to_string()));
            }
            legs.push(LegDescription { foot_link, joints });
        }
        let legs: [LegDescription; 4] = legs
            .try_into()
            .map_err(|_| invalid(file, "legs", "internal: not 4 legs".to_string()))?;
        raw.gait.validate().map_err(|e| match e {
            RobotFileError::Invalid { key, reason, .. } => invalid(file, &key, reason),
            other => other,
        })?;
        let urdf = PathBuf::from(urdf);
        let urdf_path = if urdf.is_absolute() {
            urdf
        } else {
            base_dir.as_ref().join(urdf)
        };
        Ok(Self {
            path: file.to_path_buf(),
            urdf_path,
            description: QuadrupedDescription { base_link, legs },
            gait: raw.gait,
        })
    }

    /// Reads the URDF and builds the model with this file's description
    /// ([`RobotModel::from_urdf_file`]).
    ///
    /// # Errors
    /// [`RobotFileError::Urdf`] naming the robot file and the URDF file, with the model
    /// loader's error (which names the link or joint).
    pub fn model(&self) -> Result<RobotModel, RobotFileError> {
        RobotModel::from_urdf_file(&self.urdf_path, &self.description).map_err(|source| {
            RobotFileError::Urdf {
                file: self.path.clone(),
                urdf: self.urdf_path.clone(),
                source: Box::new(source),
            }
        })
    }

    /// The path of the crate's own robot file, `assets/quadruped.toml` (in the crate's
    /// source tree, as built).
    pub fn quadruped_default_path() -> PathBuf {
        PathBuf::from(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/assets/quadruped.toml"
        ))
    }
}
