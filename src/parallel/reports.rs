//! Waiting for the workers' reports on MT: one of each worker, the first failure
//! explained by the worker that failed on its own.

use super::protocol::Report;
use crate::error::RunError;
use crossbeam_channel::Receiver;
use std::time::Instant;

/// Wait for one report of each worker, failing on the first `Failed`.
pub(super) fn gather<const D: usize, T>(
    reports: &Receiver<(usize, Report<D>)>,
    n: usize,
    what: &str,
    mut take: impl FnMut(usize, Report<D>) -> Option<T>,
) -> Result<Vec<T>, RunError> {
    let mut out: Vec<Option<T>> = (0..n).map(|_| None).collect();
    let mut got = 0;
    while got < n {
        let (k, r) = reports.recv().map_err(|_| RunError::Worker {
            partition: None,
            message: format!("every worker stopped while MT waited for {what}"),
        })?;
        if let Report::Failed {
            message,
            neighbour_stopped,
        } = r
        {
            return Err(root_failure(reports, k, message, neighbour_stopped));
        }
        let v = take(k, r).ok_or_else(|| RunError::Worker {
            partition: Some(k),
            message: format!("sent an unexpected report while MT waited for {what}"),
        })?;
        if out[k].replace(v).is_some() {
            return Err(RunError::Worker {
                partition: Some(k),
                message: format!("reported twice while MT waited for {what}"),
            });
        }
        got += 1;
    }
    Ok(out.into_iter().flatten().collect())
}

/// The failure that explains a job's end: a worker that stopped because its neighbour did
/// is only a consequence, so wait briefly for the report of one that failed on its own.
fn root_failure<const D: usize>(
    reports: &Receiver<(usize, Report<D>)>,
    k: usize,
    message: String,
    neighbour_stopped: bool,
) -> RunError {
    let first = RunError::Worker {
        partition: Some(k),
        message,
    };
    if !neighbour_stopped {
        return first;
    }
    let deadline = Instant::now() + std::time::Duration::from_secs(2);
    while let Ok((j, r)) = reports.recv_deadline(deadline) {
        if let Report::Failed {
            message,
            neighbour_stopped: false,
        } = r
        {
            return RunError::Worker {
                partition: Some(j),
                message,
            };
        }
    }
    first
}
