//! Where a profile comes from: a built-in one or a measured point-list
//! file, as users name them (`s1002`, `60e1`, or a path).

use std::fmt;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde::{Deserialize, Deserializer, Serialize, Serializer};

use super::{MeasuredProfile, PointListOptions, Profile, Rail60E1, S1002};
use crate::error::Result;

/// A profile: a built-in one or a point-list file.
///
/// The names are those of `conicity geometry --wheel/--rail`, of the
/// `[contact]` table of the `estimate` configuration and of a scenario's
/// `[contact]` table: `s1002` for a wheel and `60e1` for a rail (any case),
/// anything else is a file path.
///
/// # Example
/// ```
/// use models_rail::profile::{Profile, ProfileSource};
/// use std::path::Path;
/// assert_eq!(ProfileSource::wheel("S1002"), ProfileSource::S1002);
/// assert_eq!(ProfileSource::rail("60e1"), ProfileSource::Rail60E1);
/// let worn = ProfileSource::wheel("worn.csv").relative_to(Path::new("/data/run3"));
/// assert_eq!(worn, ProfileSource::File("/data/run3/worn.csv".into()));
/// assert_eq!(worn.name(), "worn");
/// let s1002 = ProfileSource::S1002.load()?;
/// assert_eq!(s1002.height_mm(0.0), Some(0.0));
/// # Ok::<(), models_rail::RailError>(())
/// ```
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ProfileSource {
    /// The analytic S1002 wheel (EN 13715).
    S1002,
    /// The analytic 60E1 rail head (EN 13674-1).
    Rail60E1,
    /// A measured point list (lateral, vertical in mm, the orientation of
    /// `docs/geometry.md`), read by [`MeasuredProfile::from_file`] with the
    /// default [`PointListOptions`].
    File(PathBuf),
}

impl ProfileSource {
    /// A wheel: `s1002` (any case) or a file path.
    pub fn wheel(text: &str) -> ProfileSource {
        if text.eq_ignore_ascii_case("s1002") {
            ProfileSource::S1002
        } else {
            ProfileSource::File(PathBuf::from(text))
        }
    }

    /// A rail: `60e1` (any case) or a file path.
    pub fn rail(text: &str) -> ProfileSource {
        if text.eq_ignore_ascii_case("60e1") {
            ProfileSource::Rail60E1
        } else {
            ProfileSource::File(PathBuf::from(text))
        }
    }

    /// Either built-in name (`s1002`, `60e1`, any case) or a file path.
    pub fn from_name(text: &str) -> ProfileSource {
        if text.eq_ignore_ascii_case("60e1") {
            ProfileSource::Rail60E1
        } else {
            ProfileSource::wheel(text)
        }
    }

    /// The same source with a relative file path taken relative to `dir`.
    pub fn relative_to(self, dir: &Path) -> ProfileSource {
        match self {
            ProfileSource::File(p) if p.is_relative() => ProfileSource::File(dir.join(p)),
            other => other,
        }
    }

    /// The file, for a measured profile.
    pub fn path(&self) -> Option<&Path> {
        match self {
            ProfileSource::File(p) => Some(p),
            _ => None,
        }
    }

    /// Loads the profile.
    ///
    /// # Errors
    /// For a file: [`crate::RailError::Io`] if it cannot be read,
    /// [`crate::RailError::Parse`] with its line for a malformed point list.
    pub fn load(&self) -> Result<Arc<dyn Profile>> {
        Ok(match self {
            ProfileSource::S1002 => Arc::new(S1002::new()),
            ProfileSource::Rail60E1 => Arc::new(Rail60E1::new()),
            ProfileSource::File(path) => Arc::new(MeasuredProfile::from_file(
                path,
                &PointListOptions::default(),
            )?),
        })
    }

    /// A short name: `S1002`, `60E1` or the file name without extension.
    pub fn name(&self) -> String {
        match self {
            ProfileSource::S1002 => "S1002".into(),
            ProfileSource::Rail60E1 => "60E1".into(),
            ProfileSource::File(p) => p.file_stem().map_or_else(
                || p.display().to_string(),
                |s| s.to_string_lossy().into_owned(),
            ),
        }
    }
}

impl fmt::Display for ProfileSource {
    /// `s1002`, `60e1` or the path: what [`ProfileSource::from_name`] reads.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ProfileSource::S1002 => f.write_str("s1002"),
            ProfileSource::Rail60E1 => f.write_str("60e1"),
            ProfileSource::File(p) => write!(f, "{}", p.display()),
        }
    }
}

impl Serialize for ProfileSource {
    fn serialize<S: Serializer>(&self, serializer: S) -> std::result::Result<S::Ok, S::Error> {
        serializer.serialize_str(&self.to_string())
    }
}

impl<'de> Deserialize<'de> for ProfileSource {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> std::result::Result<Self, D::Error> {
        let text = String::deserialize(deserializer)?;
        Ok(ProfileSource::from_name(&text))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_and_paths() {
        assert_eq!(ProfileSource::wheel("s1002"), ProfileSource::S1002);
        // A wheel called 60e1 is a file: the built-in name is a rail's.
        assert_eq!(
            ProfileSource::wheel("60e1"),
            ProfileSource::File("60e1".into())
        );
        assert_eq!(ProfileSource::rail("60E1"), ProfileSource::Rail60E1);
        assert_eq!(
            ProfileSource::File("/abs/w.csv".into()).relative_to(Path::new("/x")),
            ProfileSource::File("/abs/w.csv".into())
        );
        assert_eq!(
            ProfileSource::S1002.relative_to(Path::new("/x")),
            ProfileSource::S1002
        );
        for s in [
            ProfileSource::S1002,
            ProfileSource::Rail60E1,
            ProfileSource::File("a/b.csv".into()),
        ] {
            assert_eq!(ProfileSource::from_name(&s.to_string()), s);
        }
    }

    #[test]
    fn missing_file_is_an_io_error_naming_it() {
        let e = ProfileSource::File("/nonexistent/w.csv".into())
            .load()
            .unwrap_err();
        assert!(matches!(e, crate::RailError::Io { .. }), "{e}");
        assert!(e.to_string().contains("/nonexistent/w.csv"), "{e}");
    }
}
