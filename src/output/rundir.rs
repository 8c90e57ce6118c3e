//! The run directory: created once, never overwritten without `--force`, every file
//! written atomically (a temporary file in the same directory, then a rename).

use crate::error::RunError;
use std::io::Write;
use std::path::{Path, PathBuf};

#[derive(Debug, Clone)]
pub struct RunDir {
    pub path: PathBuf,
}

impl RunDir {
    /// Create `path`. An existing directory is an error unless `force`, in which case its
    /// files are replaced one by one as the run writes them.
    pub fn create(path: &Path, force: bool) -> Result<Self, RunError> {
        if path.exists() && !force {
            return Err(RunError::Usage(format!(
                "run directory {} exists: pass --force to overwrite it, or --out another",
                path.display()
            )));
        }
        std::fs::create_dir_all(path.join("lines")).map_err(|e| RunError::io(path, e))?;
        Ok(RunDir {
            path: path.to_path_buf(),
        })
    }

    /// Write `rel` atomically.
    pub fn write(&self, rel: &str, bytes: &[u8]) -> Result<(), RunError> {
        write_atomic(&self.path.join(rel), bytes)
    }

    /// Write `rel` as pretty JSON, atomically.
    pub fn write_json<T: serde::Serialize>(&self, rel: &str, v: &T) -> Result<(), RunError> {
        let mut s = serde_json::to_string_pretty(v).expect("serialisable");
        s.push('\n');
        self.write(rel, s.as_bytes())
    }
}

/// Write a file through a temporary sibling and a rename, so that a reader never sees a
/// half-written file and a crash leaves the previous version in place.
/// [`write_atomic`] of `value` as pretty JSON.
pub fn write_json_atomic<T: serde::Serialize>(path: &Path, value: &T) -> Result<(), RunError> {
    write_atomic(
        path,
        serde_json::to_string_pretty(value)
            .expect("serialisable")
            .as_bytes(),
    )
}

pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), RunError> {
    let dir = path.parent().unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy())
        .unwrap_or_default();
    let tmp = dir.join(format!(".{name}.{}.tmp", std::process::id()));
    let mut f = std::fs::File::create(&tmp).map_err(|e| RunError::io(&tmp, e))?;
    f.write_all(bytes).map_err(|e| RunError::io(&tmp, e))?;
    f.sync_all().map_err(|e| RunError::io(&tmp, e))?;
    drop(f);
    std::fs::rename(&tmp, path).map_err(|e| RunError::io(path, e))
}
