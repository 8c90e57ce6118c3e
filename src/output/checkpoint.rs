//! Checkpoints: the state a run needs to go on bit for bit — step, time, velocity and
//! pressure of every particle (global numbering; the pressure is the next solve's initial
//! guess) and the per-step history that `metrics.json` reports — with what it is the state
//! of: the lattice's shape and the profile fields that fix the problem, so that a resume
//! against another problem is refused, and a checksum over the whole file, so that a
//! damaged file is.
//!
//! Format 2, little-endian:
//!
//! | bytes | what |
//! |---|---|
//! | 8 | `b"EISPHCK2"` |
//! | 8 + 8 + 8 | u64 step, f64 time, f64 wall seconds of every run segment up to this one |
//! | 8 + 8 | u64 dimensions D, u64 particles n |
//! | 8 D + 8 | u64 lattice cells per axis, u64 dummy layers |
//! | 8 + 8 + L | u64 fingerprint (xxh3-64 of the next L bytes), u64 L, the fixed fields as JSON |
//! | 8 D n + 8 n | f64 velocity (component-major), f64 pressure |
//! | 8 + 20 k | u64 k (= step), k f64 Δt, k u32 iterations, k f64 residuals |
//! | 8 | xxh3-64 of every byte before it |
//!
//! A file is accepted only whole: the checksum matches, nothing trails, every value is
//! finite, the history has one entry a step and its Δt add up to the time.

use crate::error::RunError;
use crate::profile::{Profile, ProfileError};
use std::path::{Path, PathBuf};
use xxhash_rust::xxh3::xxh3_64;

const MAGIC: &[u8; 8] = b"EISPHCK2";

/// The file a run directory's newest checkpoint is in.
pub const FILE: &str = "checkpoint.bin";
/// The file the state before a blow-up or a failed solve is written to.
pub const LAST_GOOD: &str = "last-good.bin";

/// A run's state after `step` steps.
#[derive(Debug, Clone, PartialEq)]
pub struct Checkpoint {
    pub step: u64,
    pub time: f64,
    /// Wall-clock seconds of every run segment that led to this state (s).
    pub wall_seconds: f64,
    /// Lattice cells per axis (L/dp); their count is the dimensions.
    pub cells: Vec<u64>,
    pub layers: u64,
    /// The profile fields that fix the state and the physics, as JSON ([`fixed_fields`]).
    pub fixed: String,
    /// Velocity components, global numbering.
    pub u: Vec<Vec<f64>>,
    pub p: Vec<f64>,
    pub dt: Vec<f64>,
    pub iterations: Vec<u32>,
    pub residual: Vec<f64>,
}

/// The profile fields that a resumed run must share with the checkpoint: the case, the
/// domain, the lattice (dp, h/dp, the dummy layers as resolved), the fluid, the pressure
/// reference and the operators' discretisation. Everything else — `name`, `partitions`,
/// `time` (with end_time ≥ the checkpoint's time), `output`, `solver` and
/// `operators.storage` — says how far or how the same problem is run, and may change.
pub fn fixed_fields(p: &Profile) -> serde_json::Value {
    serde_json::json!({
        "dimensions": p.dimensions,
        "case": p.case,
        "domain": p.domain,
        "particles": {
            "dp": p.particles.dp,
            "h_over_dp": p.particles.h_over_dp,
            "dummy_layers": p.dummy_layers(),
        },
        "fluid": p.fluid,
        "pressure": p.pressure,
        "operators": { "gradient_correction": p.operators.gradient_correction },
    })
}

/// The first leaf where `a` and `b` differ: its dotted path and both values.
fn first_difference(
    a: &serde_json::Value,
    b: &serde_json::Value,
    at: &str,
) -> Option<(String, String, String)> {
    use serde_json::Value::Object;
    match (a, b) {
        (Object(x), Object(y)) => {
            let keys: std::collections::BTreeSet<&String> = x.keys().chain(y.keys()).collect();
            keys.into_iter().find_map(|k| {
                let path = if at.is_empty() {
                    k.clone()
                } else {
                    format!("{at}.{k}")
                };
                let null = serde_json::Value::Null;
                first_difference(x.get(k).unwrap_or(&null), y.get(k).unwrap_or(&null), &path)
            })
        }
        _ if a == b => None,
        _ => Some((at.to_string(), a.to_string(), b.to_string())),
    }
}

/// Why a checkpoint file was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct Damaged(String);

fn damaged(s: impl Into<String>) -> Damaged {
    Damaged(s.into())
}

/// A cursor over the file's bytes, every length checked before it is used.
struct Reader<'a> {
    b: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: u64, what: &str) -> Result<&'a [u8], Damaged> {
        let end = usize::try_from(n)
            .ok()
            .and_then(|n| self.at.checked_add(n))
            .filter(|&e| e <= self.b.len())
            .ok_or_else(|| damaged(format!("truncated in {what}")))?;
        let s = &self.b[self.at..end];
        self.at = end;
        Ok(s)
    }
    fn u64(&mut self, what: &str) -> Result<u64, Damaged> {
        let s = self.take(8, what)?;
        Ok(u64::from_le_bytes(s.try_into().map_err(|_| damaged(what))?))
    }
    fn f64(&mut self, what: &str) -> Result<f64, Damaged> {
        Ok(f64::from_bits(self.u64(what)?))
    }
    /// `count` values of `width` bytes, the byte count checked for overflow.
    fn array(&mut self, count: u64, width: u64, what: &str) -> Result<&'a [u8], Damaged> {
        let n = count
            .checked_mul(width)
            .ok_or_else(|| damaged(format!("{what}: impossible length {count}")))?;
        self.take(n, what)
    }
    fn f64s(&mut self, count: u64, what: &str) -> Result<Vec<f64>, Damaged> {
        let v: Vec<f64> = self
            .array(count, 8, what)?
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]))
            .collect();
        if let Some(i) = v.iter().position(|x| !x.is_finite()) {
            return Err(damaged(format!("{what}: entry {i} is {}", v[i])));
        }
        Ok(v)
    }
}

impl Checkpoint {
    pub fn to_bytes(&self) -> Vec<u8> {
        let n = self.p.len();
        let k = self.dt.len();
        let mut b = Vec::with_capacity(
            96 + self.fixed.len() + 8 * n * (self.u.len() + 1) + 20 * k + 8 * self.cells.len(),
        );
        let u64_ = |b: &mut Vec<u8>, x: u64| b.extend_from_slice(&x.to_le_bytes());
        b.extend_from_slice(MAGIC);
        u64_(&mut b, self.step);
        b.extend_from_slice(&self.time.to_le_bytes());
        b.extend_from_slice(&self.wall_seconds.to_le_bytes());
        u64_(&mut b, self.u.len() as u64);
        u64_(&mut b, n as u64);
        for &c in &self.cells {
            u64_(&mut b, c);
        }
        u64_(&mut b, self.layers);
        u64_(&mut b, xxh3_64(self.fixed.as_bytes()));
        u64_(&mut b, self.fixed.len() as u64);
        b.extend_from_slice(self.fixed.as_bytes());
        for x in self.u.iter().flatten().chain(&self.p) {
            b.extend_from_slice(&x.to_le_bytes());
        }
        u64_(&mut b, k as u64);
        for x in &self.dt {
            b.extend_from_slice(&x.to_le_bytes());
        }
        for x in &self.iterations {
            b.extend_from_slice(&x.to_le_bytes());
        }
        for x in &self.residual {
            b.extend_from_slice(&x.to_le_bytes());
        }
        let sum = xxh3_64(&b);
        u64_(&mut b, sum);
        b
    }

    /// Parse and check a checkpoint file's bytes.
    pub fn from_bytes(b: &[u8]) -> Result<Self, Damaged> {
        if b.len() < 16 || &b[..8] != MAGIC {
            return Err(if b.starts_with(b"EISPHCK") {
                damaged(format!(
                    "format {:?}, not this eisph's format 2: resume it with the eisph that \
                     wrote it, or start the run again",
                    String::from_utf8_lossy(&b[7..8.min(b.len())])
                ))
            } else {
                damaged("not an eisph checkpoint (no EISPHCK2 header)")
            });
        }
        let (body, sum) = b.split_at(b.len() - 8);
        let stored = u64::from_le_bytes(sum.try_into().map_err(|_| damaged("checksum"))?);
        if xxh3_64(body) != stored {
            return Err(damaged(
                "its checksum does not match its contents: the file is damaged or was edited",
            ));
        }
        let mut r = Reader { b: body, at: 8 };
        let step = r.u64("the step")?;
        let time = r.f64("the time")?;
        let wall_seconds = r.f64("the wall time")?;
        let d = r.u64("the dimensions")?;
        if !(2..=3).contains(&d) {
            return Err(damaged(format!("it says {d} dimensions")));
        }
        let n = r.u64("the particle count")?;
        let cells = (0..d)
            .map(|_| r.u64("the lattice cells"))
            .collect::<Result<Vec<_>, _>>()?;
        let layers = r.u64("the dummy layers")?;
        let shape: Option<u64> = cells.iter().try_fold(1u64, |acc, &c| {
            c.checked_add(1)?
                .checked_add(layers.checked_mul(2)?)
                .and_then(|m| acc.checked_mul(m))
        });
        if shape != Some(n) || n == 0 {
            return Err(damaged(format!(
                "{n} particles do not fill a lattice of {cells:?} cells and {layers} layers"
            )));
        }
        let fingerprint = r.u64("the fingerprint")?;
        let len = r.u64("the fixed fields' length")?;
        let fixed = String::from_utf8(r.take(len, "the fixed fields")?.to_vec())
            .map_err(|_| damaged("its fixed fields are not UTF-8"))?;
        if xxh3_64(fixed.as_bytes()) != fingerprint {
            return Err(damaged("its fingerprint does not match its fixed fields"));
        }
        let u = (0..d)
            .map(|a| r.f64s(n, &format!("velocity component {a}")))
            .collect::<Result<Vec<_>, _>>()?;
        let p = r.f64s(n, "the pressure")?;
        let k = r.u64("the history length")?;
        let dt = r.f64s(k, "the Δt history")?;
        let iterations = r
            .array(k, 4, "the iteration history")?
            .chunks_exact(4)
            .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect();
        let residual = r.f64s(k, "the residual history")?;
        if r.at != body.len() {
            return Err(damaged(format!(
                "{} bytes after its last field",
                body.len() - r.at
            )));
        }
        let c = Checkpoint {
            step,
            time,
            wall_seconds,
            cells,
            layers,
            fixed,
            u,
            p,
            dt,
            iterations,
            residual,
        };
        c.consistent()?;
        Ok(c)
    }

    /// The step, the time and the history agree.
    fn consistent(&self) -> Result<(), Damaged> {
        if self.dt.len() as u64 != self.step {
            return Err(damaged(format!(
                "step {} but a history of {} steps",
                self.step,
                self.dt.len()
            )));
        }
        if !(self.time >= 0.0 && self.wall_seconds >= 0.0) {
            return Err(damaged(format!(
                "time {} or wall time {} is negative",
                self.time, self.wall_seconds
            )));
        }
        if let Some(i) = self.dt.iter().position(|&x| x <= 0.0) {
            return Err(damaged(format!("Δt of step {i} is {}", self.dt[i])));
        }
        if let Some(i) = self.residual.iter().position(|&x| x < 0.0) {
            return Err(damaged(format!(
                "the residual of step {i} is {}",
                self.residual[i]
            )));
        }
        // The run adds the steps in this order, snapping the last one to the end time.
        let sum: f64 = self.dt.iter().sum();
        if (sum - self.time).abs() > 1e-9 * sum.max(self.time) {
            return Err(damaged(format!(
                "its time {} is not the sum of its {} steps, {sum}",
                self.time, self.step
            )));
        }
        Ok(())
    }

    /// Read a checkpoint file; a damaged one is the user's input (exit 2), named.
    pub fn load(path: &Path) -> Result<Self, RunError> {
        let b = std::fs::read(path).map_err(|e| {
            RunError::Usage(format!("--resume: cannot read {}: {e}", path.display()))
        })?;
        Self::from_bytes(&b).map_err(|e| {
            RunError::Usage(format!(
                "--resume: {} is not a usable checkpoint: {e}",
                path.display()
            ))
        })
    }

    /// The fingerprint of the fixed fields.
    pub fn fingerprint(&self) -> u64 {
        xxh3_64(self.fixed.as_bytes())
    }

    /// Whether `p` describes the problem this is the state of: the same lattice and fixed
    /// fields, and an end time not before this state's time. The error names the field.
    pub fn check_resumable(&self, p: &Profile) -> Result<(), ProfileError> {
        let now = fixed_fields(p);
        let then: serde_json::Value = serde_json::from_str(&self.fixed)
            .map_err(|e| ProfileError::new(".", format!("the checkpoint's fields: {e}")))?;
        if let Some((path, was, is)) = first_difference(&then, &now, "") {
            return Err(ProfileError::new(
                path,
                format!(
                    "the checkpoint is the state of a run with {was}, the profile now says \
                     {is}: a resumed run must solve the same problem (only name, partitions, \
                     time, output, solver and operators.storage may change)"
                ),
            ));
        }
        let cells: Vec<u64> = p.cells().iter().map(|&c| c as u64).collect();
        if cells != self.cells
            || self.layers != p.dummy_layers() as u64
            || self.u.len() != p.dimensions
        {
            return Err(ProfileError::new(
                "particles.dp",
                format!(
                    "the checkpoint holds a lattice of {:?} cells and {} layers, the profile \
                     makes {cells:?} and {}",
                    self.cells,
                    self.layers,
                    p.dummy_layers()
                ),
            ));
        }
        if p.time.end_time < self.time {
            return Err(ProfileError::new(
                "time.end_time",
                format!(
                    "{} is before the checkpoint's time {}: a resumed run goes on from it",
                    p.time.end_time, self.time
                ),
            ));
        }
        Ok(())
    }
}

/// The run directory and checkpoint file that `--resume PATH` names: a run directory (its
/// checkpoint.bin), or a checkpoint file inside one (its last-good.bin, say).
pub fn resume_target(path: &Path) -> (PathBuf, PathBuf) {
    if path.is_dir() {
        (path.to_path_buf(), path.join(FILE))
    } else {
        let dir = path
            .parent()
            .filter(|d| !d.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        (dir.to_path_buf(), path.to_path_buf())
    }
}

/// Before a new checkpoint.bin: keep the current one as `checkpoint-<step>.bin` (a hard
/// link, so that checkpoint.bin itself is never missing) and remove the older ones past
/// `keep` checkpoints in all.
pub fn rotate(dir: &crate::output::RunDir, keep: usize) -> Result<(), RunError> {
    let cur = dir.path.join(FILE);
    if keep > 1
        && let Some(s) = peek_step(&cur)
    {
        let name = format!("checkpoint-{s:010}.bin");
        let old = dir.path.join(&name);
        if !old.exists() {
            dir.record(&name)?;
            std::fs::hard_link(&cur, &old).map_err(|e| RunError::io(&old, e))?;
        }
    }
    let mut older: Vec<PathBuf> = std::fs::read_dir(&dir.path)
        .map_err(|e| RunError::io(&dir.path, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("checkpoint-") && n.ends_with(".bin"))
        })
        .collect();
    // Zero-padded steps: the names sort as the steps do.
    older.sort();
    let surplus = older.len().saturating_sub(keep.saturating_sub(1));
    for o in &older[..surplus] {
        std::fs::remove_file(o).map_err(|e| RunError::io(o, e))?;
    }
    Ok(())
}

/// The step of the checkpoint in `path`, read from its header alone (for naming it when a
/// newer one takes its place); None when it cannot be read.
pub fn peek_step(path: &Path) -> Option<u64> {
    use std::io::Read;
    let mut head = [0u8; 16];
    std::fs::File::open(path).ok()?.read_exact(&mut head).ok()?;
    (&head[..8] == MAGIC).then(|| u64::from_le_bytes(head[8..16].try_into().unwrap_or([0; 8])))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Checkpoint {
        Checkpoint {
            step: 2,
            time: 0.125,
            wall_seconds: 1.5,
            cells: vec![1, 2],
            layers: 0,
            fixed: r#"{"a":1}"#.into(),
            u: vec![
                vec![1.0, -2.5, 0.0, 4.0, 5.0, 6.0],
                vec![f64::MIN_POSITIVE, 3.0, 0.0, 1.0, 2.0, 3.0],
            ],
            p: vec![0.5, -0.25, 0.0, 1.0, 2.0, 3.0],
            dt: vec![0.1, 0.025],
            iterations: vec![6, 7],
            residual: vec![1e-13, 2e-13],
        }
    }

    #[test]
    fn round_trips_and_rejects_truncation_and_trailing_bytes() {
        let c = sample();
        let b = c.to_bytes();
        assert_eq!(Checkpoint::from_bytes(&b).unwrap(), c);
        assert!(Checkpoint::from_bytes(&b[..b.len() - 1]).is_err());
        let mut t = b.clone();
        t.push(0);
        assert!(Checkpoint::from_bytes(&t).is_err());
        assert!(Checkpoint::from_bytes(b"EISPHCK1").is_err());
    }

    /// Every single bit flip anywhere in the file is caught.
    #[test]
    fn every_bit_flip_is_rejected() {
        let b = sample().to_bytes();
        for i in 0..b.len() * 8 {
            let mut f = b.clone();
            f[i / 8] ^= 1 << (i % 8);
            assert!(
                Checkpoint::from_bytes(&f).is_err(),
                "a flip of bit {} of byte {} was accepted",
                i % 8,
                i / 8
            );
        }
    }

    /// A consistent checksum over inconsistent contents is still refused.
    #[test]
    fn inconsistent_contents_are_rejected() {
        let bad = |edit: &dyn Fn(&mut Checkpoint), what: &str| {
            let mut c = sample();
            edit(&mut c);
            let e = Checkpoint::from_bytes(&c.to_bytes())
                .unwrap_err()
                .to_string();
            assert!(e.contains(what), "{what}: {e}");
        };
        bad(&|c| c.u[1][2] = f64::NAN, "velocity component 1");
        bad(&|c| c.p[0] = f64::INFINITY, "pressure");
        bad(&|c| c.step = 1_150_000_000_000_000_000, "history of 2");
        bad(&|c| c.time = 0.5, "not the sum");
        bad(&|c| c.dt = vec![0.125, 0.0], "Δt of step 1");
        bad(&|c| c.cells = vec![2, 2], "do not fill");
        bad(&|c| c.residual[0] = -1.0, "residual");
    }

    #[test]
    fn a_resume_names_the_changed_field() {
        let p = crate::profile::parse(
            r#"{"name": "t", "dimensions": 2,
                "case": {"type": "taylor_green", "wavenumber": 6.283185307179586},
                "domain": {"length": [1.0, 1.0]}, "particles": {"dp": 0.05},
                "fluid": {"density": 1.0, "reynolds": 100.0},
                "time": {"end_time": 0.1}}"#,
        )
        .unwrap();
        let c = Checkpoint {
            cells: vec![20, 20],
            layers: 3,
            fixed: fixed_fields(&p).to_string(),
            time: 0.05,
            ..sample()
        };
        assert!(c.check_resumable(&p).is_ok());
        let mut q = p.clone();
        q.time.end_time = 0.2;
        q.time.dt_factor = 40.0;
        q.solver.tolerance = crate::profile::Tolerance::Relative(1e-8);
        q.name = "other".into();
        assert!(c.check_resumable(&q).is_ok(), "safe fields may change");
        let mut q = p.clone();
        q.particles.dp = 0.025;
        assert_eq!(c.check_resumable(&q).unwrap_err().path, "particles.dp");
        let mut q = p.clone();
        q.fluid.reynolds = 1000.0;
        assert_eq!(c.check_resumable(&q).unwrap_err().path, "fluid.reynolds");
        let mut q = p.clone();
        q.fluid.body_force = Some(vec![0.0, -1.0]);
        assert_eq!(c.check_resumable(&q).unwrap_err().path, "fluid.body_force");
        let mut q = p.clone();
        q.time.end_time = 0.04;
        assert_eq!(c.check_resumable(&q).unwrap_err().path, "time.end_time");
    }
}
