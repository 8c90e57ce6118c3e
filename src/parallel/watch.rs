//! Rank 0's watch over the solver ranks, so that a rank that stops (SIGSTOP, a hung
//! node, a lost process) ends the job promptly with its name instead of stalling it.
//!
//! - Before rank 0 enters a solve (whose MPI collectives would wait for every rank with
//!   no bound and no way out), it waits until each solver rank has taken the step's
//!   command up (the rank writes the step into its control block's `TAKEN` word). The
//!   wait sleeps between looks (no spinning), gives way to a signal (SIGTERM, SIGINT) and
//!   ends after the rank timeout with an error naming the rank and the step.
//! - A rank that stops inside a solve leaves rank 0 inside hypre's collectives: a watch
//!   thread sees that the step has made no progress for the rank timeout (or for a few
//!   seconds after a signal) and ends the process, with the failure record written and
//!   the ranks that had not finished the step (`SOLVED`) named; mpirun then ends the job.
//!
//! The rank timeout is `--rank-timeout` seconds where given, else [`DEFAULT_SECONDS`] or
//! [`STEP_FACTOR`] times the slowest step so far, whichever is longer.

use super::protocol::control;
use crate::error::RunError;
use ipc::host::SharedBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// The rank timeout's floor (s) when `--rank-timeout` is not given.
pub const DEFAULT_SECONDS: f64 = 120.0;
/// The rank timeout is at least this many times the slowest step so far.
pub const STEP_FACTOR: f64 = 50.0;
/// After a signal, how long a step may still wait for the ranks before the job ends (s).
pub const SIGNAL_GRACE_SECONDS: f64 = 5.0;

/// What the main loop and the watch thread share.
pub struct Watch {
    controls: Arc<Vec<SharedBuf<u32>>>,
    /// The world rank of the first control block's solver rank.
    first_rank: usize,
    terminate: Option<Arc<AtomicBool>>,
    floor: f64,
    /// `--rank-timeout` was given: it is the timeout.
    given: bool,
    start: Instant,
    /// The step in progress.
    step: AtomicU64,
    /// When the main loop last made progress (ms since `start`).
    progress_ms: AtomicU64,
    /// The slowest step so far (µs).
    slowest_us: AtomicU64,
    /// Set when the loop is over: the thread ends.
    done: AtomicBool,
    /// The step of the newest checkpoint (u64::MAX: none yet).
    checkpoint_step: AtomicU64,
    /// The run's metrics.json, where a signal is recorded at once ([`Watch::watch`]).
    metrics: Option<std::path::PathBuf>,
    /// Held while a signal's record is written: the signal thread, the watch thread and
    /// the main loop may each write one, and the run's final record closes them out.
    recording: std::sync::Mutex<()>,
    /// The run's final record is written (or being written): no signal's record may
    /// replace it.
    closed: AtomicBool,
    /// A second signal came: the process ends within moments, and its record goes first
    /// ([`Watch::yield_to_second`]).
    second: AtomicBool,
}

/// The watch of this process's run, for the signal thread ([`on_signal`]); a weak
/// reference, so that a run that ended (its watch dropped) records nothing more.
static CURRENT: std::sync::Mutex<Option<std::sync::Weak<Watch>>> = std::sync::Mutex::new(None);

/// A signal came (SIGTERM, SIGINT, SIGHUP, or a solver rank's SIGUSR1); `second`: a second
/// one, which ends the process once this returns. Where this process runs a time loop,
/// metrics.json records it at once (not at the watch thread's next look, nor after the
/// signal's checkpoint), naming the newest checkpoint, so that mpirun's kill finds the
/// signal recorded.
pub fn on_signal(second: bool) {
    let watch = CURRENT
        .lock()
        .ok()
        .and_then(|w| w.as_ref().and_then(std::sync::Weak::upgrade));
    if let Some(w) = watch {
        if second {
            w.second.store(true, Ordering::SeqCst);
        }
        w.record(w.step.load(Ordering::Relaxed), second);
    }
}

impl Watch {
    /// A watch over `controls` (solver ranks `first_rank`, `first_rank` + 1, …), with the
    /// rank timeout's floor `seconds` (None: [`DEFAULT_SECONDS`]).
    pub fn new(
        controls: Arc<Vec<SharedBuf<u32>>>,
        first_rank: usize,
        terminate: Option<Arc<AtomicBool>>,
        seconds: Option<f64>,
        metrics: Option<std::path::PathBuf>,
    ) -> Arc<Self> {
        // A resumed run's directory may hold a checkpoint already.
        let newest = metrics
            .as_ref()
            .and_then(|m| m.parent())
            .and_then(|d| crate::output::checkpoint::peek_step(&d.join("checkpoint.bin")));
        let w = Arc::new(Watch {
            checkpoint_step: AtomicU64::new(newest.unwrap_or(u64::MAX)),
            metrics,
            recording: std::sync::Mutex::new(()),
            closed: AtomicBool::new(false),
            second: AtomicBool::new(false),
            controls,
            first_rank,
            terminate,
            floor: seconds.unwrap_or(DEFAULT_SECONDS),
            given: seconds.is_some(),
            start: Instant::now(),
            step: AtomicU64::new(0),
            progress_ms: AtomicU64::new(0),
            slowest_us: AtomicU64::new(0),
            done: AtomicBool::new(false),
        });
        if let Ok(mut c) = CURRENT.lock() {
            *c = Some(Arc::downgrade(&w));
        }
        w
    }

    /// The run's final record is about to be written: no signal's record replaces it
    /// from now on. Hold the guard while it is written (a second signal's exit waits).
    pub fn close(&self) -> std::sync::MutexGuard<'_, ()> {
        self.yield_to_second();
        let held = self
            .recording
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        self.closed.store(true, Ordering::Relaxed);
        held
    }

    /// The rank timeout now (s): `--rank-timeout` as given, else the default floor or
    /// [`STEP_FACTOR`] slowest steps, whichever is longer.
    pub fn limit(&self) -> f64 {
        let slowest = self.slowest_us.load(Ordering::Relaxed) as f64 * 1e-6;
        if self.given {
            self.floor
        } else {
            self.floor.max(STEP_FACTOR * slowest)
        }
    }

    fn now_ms(&self) -> u64 {
        self.start.elapsed().as_millis() as u64
    }

    fn signalled(&self) -> bool {
        self.terminate
            .as_ref()
            .is_some_and(|f| f.load(Ordering::Relaxed))
    }

    /// The main loop is alive (in `step`).
    pub fn progress(&self, step: u64) {
        self.step.store(step, Ordering::Relaxed);
        self.progress_ms.store(self.now_ms(), Ordering::Relaxed);
    }

    /// Write checkpoint.bin (`save`) holding `step`, and tell the watch once it is on
    /// disk. Both happen under the lock a signal's record takes, so that a record never
    /// names the previous checkpoint while this one is being renamed into place: a second
    /// signal's record waits for the write (its exit is bounded by the signal thread's own
    /// 2 s, after which the record the first signal left stands, naming the previous
    /// checkpoint, and the write it cut short left that one in place).
    pub fn checkpointing<E>(
        &self,
        step: u64,
        save: impl FnOnce() -> Result<(), E>,
    ) -> Result<(), E> {
        self.yield_to_second();
        let _held = self
            .recording
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        save()?;
        self.checkpoint_step.store(step, Ordering::Relaxed);
        Ok(())
    }

    /// A step took `seconds`.
    pub fn step_took(&self, seconds: f64) {
        self.slowest_us
            .fetch_max((seconds * 1e6) as u64, Ordering::Relaxed);
    }

    /// Wait until every solver rank has taken up `step`'s command: sleeping between
    /// looks, until the rank timeout, or a few seconds after a signal.
    pub fn await_taken(&self, step: u64) -> Result<(), RunError> {
        let mark = control::mark(step);
        let t0 = Instant::now();
        let mut pause = Backoff::new(Duration::from_millis(20));
        let mut signalled_at: Option<Instant> = None;
        loop {
            let late = self
                .controls
                .iter()
                .position(|c| c.word(control::TAKEN).load(Ordering::Acquire) != mark);
            let Some(k) = late else {
                return Ok(());
            };
            let waited = t0.elapsed().as_secs_f64();
            if self.signalled() {
                let at = *signalled_at.get_or_insert_with(Instant::now);
                if at.elapsed().as_secs_f64() > SIGNAL_GRACE_SECONDS {
                    return Err(RunError::RankSilent {
                        rank: k + self.first_rank,
                        step,
                        waited,
                        what: "has not taken up the solve, and a signal asked the job to \
                               stop: it ends without a checkpoint of this step"
                            .into(),
                    });
                }
            }
            let limit = self.limit();
            if waited > limit {
                return Err(RunError::RankSilent {
                    rank: k + self.first_rank,
                    step,
                    waited,
                    what: format!(
                        "has not taken up the solve within the rank timeout of {limit:.0} s \
                         (--rank-timeout, or by default {STEP_FACTOR} times the slowest \
                         step): it is stopped, hung or gone"
                    ),
                });
            }
            pause.wait();
        }
    }

    /// The solver ranks (1, 2, …) that have not finished solving `step`.
    fn unsolved(&self, step: u64) -> Vec<usize> {
        let mark = control::mark(step);
        self.controls
            .iter()
            .enumerate()
            .filter(|(_, c)| c.word(control::SOLVED).load(Ordering::Acquire) != mark)
            .map(|(k, _)| k + self.first_rank)
            .collect()
    }

    /// Start the watch thread: it ends the process (exit 1, the failure record written)
    /// when the main loop makes no progress for the rank timeout, or for
    /// [`SIGNAL_GRACE_SECONDS`] after a signal. It ends when the guard is dropped.
    pub fn start(self: &Arc<Self>) -> Watching {
        self.done.store(false, Ordering::Relaxed);
        self.progress_ms.store(self.now_ms(), Ordering::Relaxed);
        let w = self.clone();
        let thread = std::thread::Builder::new()
            .name("watch".into())
            .spawn(move || w.watch())
            .ok();
        Watching {
            watch: self.clone(),
            thread,
        }
    }

    /// What a signal leaves in metrics.json, before the job's final record is written
    /// over it: so that a job that mpirun (or anyone) kills first says how it ended and
    /// where its newest state is, never "running". The watch thread writes it as soon as
    /// it sees the signal (naming the newest periodic checkpoint); the main loop writes
    /// it again once the signal's own checkpoint is on disk, since the loop may see the
    /// signal, checkpoint and end (stopping this thread) before the thread has looked.
    pub fn record_signal(&self, step: u64) {
        self.yield_to_second();
        self.record(step, false);
    }

    /// After a second signal the process ends as soon as its record is written (the
    /// signal thread's exit, bounded by 2 s): the main loop writes nothing more (no
    /// checkpoint, no record of its own), so that it cannot take the record's lock first
    /// and leave the record naming a checkpoint older than the file, or the run's final
    /// record in place of the second signal's.
    fn yield_to_second(&self) {
        while self.second.load(Ordering::SeqCst) {
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// [`Watch::record_signal`]; `second`: a second signal, which ends the process at once.
    /// Written in place at once ([`crate::output::Flush::Now`]): an fsync on a busy disk
    /// can outlast mpirun's grace.
    fn record(&self, step: u64, second: bool) {
        let Some(path) = &self.metrics else {
            return;
        };
        let held = self
            .recording
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        // A second signal's process ends once this returns: the lock stays held until
        // then, so that no checkpoint is renamed into place after the record named the
        // one before it ([`Watch::checkpointing`] waits on it).
        let _held = if second {
            std::mem::forget(held);
            None
        } else {
            Some(held)
        };
        // The run's final record, or a failure another rank recorded first, stands.
        if self.closed.load(Ordering::Relaxed) || crate::output::recorded_failure(path) {
            return;
        }
        let dir = path.parent().unwrap_or(std::path::Path::new("."));
        let (status, text, at) = match self.checkpoint_step.load(Ordering::Relaxed) {
            u64::MAX => (
                crate::output::Status::Failed,
                format!(
                    "a signal stopped the run in step {step}, before any checkpoint was \
                     written: there is nothing to resume from"
                ),
                Some(step),
            ),
            k if second => (
                crate::output::Status::Terminated,
                format!(
                    "a second signal ended the process at once in step {step}, before the \
                     run's final record was written: checkpoint.bin holds step {k}; \
                     continue with `eisph run --resume {}`",
                    dir.display()
                ),
                None,
            ),
            k if k == step => (
                crate::output::Status::Terminated,
                format!(
                    "a signal stopped the run after step {step}, and the process ended \
                     before the run's final record was written: checkpoint.bin holds step \
                     {k}; that is the signal's own checkpoint: continue with \
                     `eisph run --resume {}`",
                    dir.display()
                ),
                None,
            ),
            k => (
                crate::output::Status::Terminated,
                format!(
                    "a signal stopped the run in step {step}, and the process ended before \
                     the signal's own checkpoint was written: checkpoint.bin holds step {k}; \
                     continue with `eisph run --resume {}`",
                    dir.display()
                ),
                None,
            ),
        };
        if let Err(e) =
            crate::output::record_status(path, status, &text, at, crate::output::Flush::Now)
        {
            tracing::warn!("the signal could not be recorded in metrics.json: {e}");
        }
    }

    fn watch(&self) {
        let mut signalled_at: Option<(Instant, u64)> = None;
        while !self.done.load(Ordering::Relaxed) {
            std::thread::sleep(Duration::from_millis(100));
            if self.controls.is_empty() {
                if self.signalled() && signalled_at.is_none() {
                    signalled_at = Some((Instant::now(), 0));
                    self.record_signal(self.step.load(Ordering::Relaxed));
                }
                continue;
            }
            let idle = (self.now_ms() - self.progress_ms.load(Ordering::Relaxed)) as f64 * 1e-3;
            let step = self.step.load(Ordering::Relaxed);
            let progress = self.progress_ms.load(Ordering::Relaxed);
            let mut why = None;
            if self.signalled() {
                if signalled_at.is_none() {
                    self.record_signal(step);
                }
                let (at, seen) = *signalled_at.get_or_insert((Instant::now(), progress));
                // A step may still take its time after a signal (a long solve): the job
                // ends only once the step has gone on well past the slowest so far.
                let grace = (SIGNAL_GRACE_SECONDS + 2.0)
                    .max(3.0 * self.slowest_us.load(Ordering::Relaxed) as f64 * 1e-6);
                if seen == progress && at.elapsed().as_secs_f64() > grace {
                    why = Some(format!(
                        "a signal asked the job to stop while step {step} waited {idle:.1} s \
                         in the solve"
                    ));
                }
            }
            // Past the waits' own limit, so that a wait that can name its rank does.
            let limit = self.limit() + 2.0;
            if why.is_none() && idle > limit {
                why = Some(format!(
                    "step {step} has made no progress for {idle:.0} s, past the rank timeout \
                     of {limit:.0} s (--rank-timeout, or {STEP_FACTOR} times the slowest step)"
                ));
            }
            if let Some(why) = why {
                let late = self.unsolved(step);
                let ranks = if late.is_empty() {
                    "no solver rank is behind: rank 0 itself is stuck".to_string()
                } else {
                    format!(
                        "solver rank(s) {} have not finished it (stopped, hung or gone)",
                        late.iter()
                            .map(|r| r.to_string())
                            .collect::<Vec<_>>()
                            .join(", ")
                    )
                };
                crate::output::last_word::fail_now(&format!("{why}: {ranks}; the job ends"), step);
            }
        }
    }
}

/// The watch thread while it runs; dropping it ends the thread.
pub struct Watching {
    watch: Arc<Watch>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Drop for Watching {
    fn drop(&mut self) {
        self.watch.done.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// The pauses between looks of a wait that is short as a rule and long only when
/// something is wrong: yielding the core for the first [`Backoff::SPIN`] (a step's usual
/// wait costs no sleep's latency), then sleeps that double up to a cap (a long wait
/// leaves the core idle).
struct Backoff {
    start: Instant,
    sleep: Duration,
    cap: Duration,
}

impl Backoff {
    const SPIN: Duration = Duration::from_micros(200);

    fn new(cap: Duration) -> Self {
        Backoff {
            start: Instant::now(),
            sleep: Duration::from_micros(10),
            cap,
        }
    }

    fn wait(&mut self) {
        if self.start.elapsed() < Self::SPIN {
            std::thread::yield_now();
        } else {
            std::thread::sleep(self.sleep);
            self.sleep = (self.sleep * 2).min(self.cap);
        }
    }
}

/// MPI_Barrier without its busy wait: an MPI_Ibarrier tested with [`Backoff`]'s pauses
/// (sleeps up to 1 ms), so that a rank waiting for a stopped one leaves its core idle.
pub fn quiet_barrier<C: mpi::collective::CommunicatorCollectives>(c: &C) {
    let mut req = c.immediate_barrier();
    let mut pause = Backoff::new(Duration::from_millis(1));
    loop {
        match req.test() {
            Ok(_) => return,
            Err(r) => req = r,
        }
        pause.wait();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A second signal that comes while a checkpoint is being written names the checkpoint
    /// that is on disk once the process ends: its record waits for the write, and no
    /// checkpoint lands after it.
    #[test]
    fn a_second_signal_during_a_checkpoint_names_the_one_on_disk() {
        let dir = tempfile::tempdir().unwrap();
        let metrics = dir.path().join("metrics.json");
        std::fs::write(&metrics, r#"{"status": "running"}"#).unwrap();
        let w = Watch::new(Arc::new(Vec::new()), 1, None, None, Some(metrics.clone()));
        w.checkpointing(5, || Ok::<(), ()>(())).unwrap();
        w.progress(6);
        let (started_tx, started) = std::sync::mpsc::channel();
        let writer = {
            let w = w.clone();
            std::thread::spawn(move || {
                w.checkpointing(6, || {
                    started_tx.send(()).unwrap();
                    std::thread::sleep(Duration::from_millis(300));
                    Ok::<(), ()>(())
                })
            })
        };
        started.recv().unwrap();
        w.record(6, true);
        writer.join().unwrap().unwrap();
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&metrics).unwrap()).unwrap();
        let text = v["error"].as_str().unwrap();
        assert!(
            text.contains("a second signal ended the process at once")
                && text.contains("checkpoint.bin holds step 6;"),
            "{text}"
        );
        // After the record no checkpoint lands: a later write waits (the process ends).
        let (done_tx, done) = std::sync::mpsc::channel();
        let later = {
            let w = w.clone();
            std::thread::spawn(move || {
                let r = w.checkpointing(7, || Ok::<(), ()>(()));
                let _ = done_tx.send(());
                r
            })
        };
        assert!(done.recv_timeout(Duration::from_millis(300)).is_err());
        drop(later);
    }
}
