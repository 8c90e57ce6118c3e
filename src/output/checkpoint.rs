//! Checkpoints: the state a run needs to go on bit for bit — step, time, velocity and
//! pressure of every particle (global numbering; the pressure is the next solve's initial
//! guess) and the per-step history that `metrics.json` reports.
//!
//! `checkpoint.bin`, written atomically (the previous file stays until the new one is
//! complete). Layout, little-endian: b"EISPHCK1", then u64 step, f64 time, u64 dimensions
//! D, u64 particles n, D·n f64 velocity (component-major), n f64 pressure, u64 steps k of
//! history, k f64 Δt, k u32 iterations, k f64 residuals.

use crate::error::RunError;
use std::path::Path;

const MAGIC: &[u8; 8] = b"EISPHCK1";

/// A run's state after `step` steps.
#[derive(Debug, Clone, PartialEq)]
pub struct Checkpoint {
    pub step: u64,
    pub time: f64,
    /// Velocity components, global numbering.
    pub u: Vec<Vec<f64>>,
    pub p: Vec<f64>,
    pub dt: Vec<f64>,
    pub iterations: Vec<u32>,
    pub residual: Vec<f64>,
}

impl Checkpoint {
    pub fn to_bytes(&self) -> Vec<u8> {
        let n = self.p.len();
        let mut b = Vec::with_capacity(48 + 8 * n * (self.u.len() + 1) + 20 * self.dt.len());
        b.extend_from_slice(MAGIC);
        b.extend_from_slice(&self.step.to_le_bytes());
        b.extend_from_slice(&self.time.to_le_bytes());
        b.extend_from_slice(&(self.u.len() as u64).to_le_bytes());
        b.extend_from_slice(&(n as u64).to_le_bytes());
        for c in &self.u {
            c.iter().for_each(|x| b.extend_from_slice(&x.to_le_bytes()));
        }
        self.p
            .iter()
            .for_each(|x| b.extend_from_slice(&x.to_le_bytes()));
        b.extend_from_slice(&(self.dt.len() as u64).to_le_bytes());
        self.dt
            .iter()
            .for_each(|x| b.extend_from_slice(&x.to_le_bytes()));
        self.iterations
            .iter()
            .for_each(|x| b.extend_from_slice(&x.to_le_bytes()));
        self.residual
            .iter()
            .for_each(|x| b.extend_from_slice(&x.to_le_bytes()));
        b
    }

    pub fn from_bytes(b: &[u8]) -> Result<Self, String> {
        let mut at = 0usize;
        let mut take = |n: usize| -> Result<&[u8], String> {
            let s = b.get(at..at + n).ok_or("the checkpoint is truncated")?;
            at += n;
            Ok(s)
        };
        if take(8)? != MAGIC {
            return Err("not an eisph checkpoint (bad magic)".into());
        }
        let u64_ = |s: &[u8]| u64::from_le_bytes(s.try_into().expect("8"));
        let f64_ = |s: &[u8]| f64::from_le_bytes(s.try_into().expect("8"));
        let step = u64_(take(8)?);
        let time = f64_(take(8)?);
        let d = u64_(take(8)?) as usize;
        let n = u64_(take(8)?) as usize;
        if !(2..=3).contains(&d) {
            return Err(format!("the checkpoint says {d} dimensions"));
        }
        let mut u = Vec::with_capacity(d);
        for _ in 0..d {
            u.push(take(8 * n)?.chunks_exact(8).map(f64_).collect());
        }
        let p = take(8 * n)?.chunks_exact(8).map(f64_).collect();
        let k = u64_(take(8)?) as usize;
        let dt = take(8 * k)?.chunks_exact(8).map(f64_).collect();
        let iterations = take(4 * k)?
            .chunks_exact(4)
            .map(|s| u32::from_le_bytes(s.try_into().expect("4")))
            .collect();
        let residual = take(8 * k)?.chunks_exact(8).map(f64_).collect();
        Ok(Checkpoint {
            step,
            time,
            u,
            p,
            dt,
            iterations,
            residual,
        })
    }

    /// Read `checkpoint.bin` of a run directory.
    pub fn load(dir: &Path) -> Result<Self, RunError> {
        let path = dir.join("checkpoint.bin");
        let b = std::fs::read(&path).map_err(|e| RunError::io(&path, e))?;
        Self::from_bytes(&b).map_err(|e| RunError::Usage(format!("{}: {e}", path.display())))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_and_rejects_truncation() {
        let c = Checkpoint {
            step: 7,
            time: 0.125,
            u: vec![vec![1.0, -2.5], vec![f64::MIN_POSITIVE, 3.0]],
            p: vec![0.5, -0.25],
            dt: vec![0.1, 0.025],
            iterations: vec![6, 7],
            residual: vec![1e-13, 2e-13],
        };
        let b = c.to_bytes();
        assert_eq!(Checkpoint::from_bytes(&b).unwrap(), c);
        assert!(Checkpoint::from_bytes(&b[..b.len() - 1]).is_err());
        assert!(Checkpoint::from_bytes(b"EISPHCK2").is_err());
    }
}
