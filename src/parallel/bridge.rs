//! What crosses between nodes, over MPI: rank 0's commands to the workers of other nodes
//! and their reports back, the halos between the last partition of one node and the
//! first of the next, the node leaders' solve and stop orders, and the signals of any rank.
//!
//! Inside a node these go through `crossbeam-channel` queues (and the solver ranks'
//! doorbells); a [`Bridge`] joins those queues to MPI on a communicator of their own (a
//! duplicate of `MPI_COMM_WORLD`, so that nothing here can match hypre's messages). Each
//! process with a bridge runs two threads: the uplink sends what the queues hand it
//! (blocking sends, one at a time, in order), the downlink receives whatever comes and
//! puts it into the queue it belongs to. The downlink looks for messages with
//! `MPI_Improbe` and sleeps between looks (20 µs, growing to 1 ms while nothing comes), so
//! that a waiting process does not spin a core as a blocking receive would in Open MPI.
//! Messages are serde values in postcard's encoding (f64 as their 8 bytes, NaN and
//! infinities included).
//!
//! Several threads call MPI then, so a job on several nodes needs `MPI_THREAD_MULTIPLE`
//! (checked at start-up).

use super::protocol::{Command, HaloMsg, Report};
use crate::backend::HaloField;
use crate::error::RunError;
use crossbeam_channel::{Receiver, Sender, unbounded};
use mpi::point_to_point::{Destination, MatchedReceiveVec, Source};

use mpi::topology::{Communicator, SimpleCommunicator};
use std::collections::HashMap;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// The messages' tags.
pub mod tag {
    /// Rank 0 → a leader: [`super::ToWorker`].
    pub const COMMAND: i32 = 1;
    /// A leader → rank 0: [`super::FromWorker`].
    pub const REPORT: i32 = 2;
    /// Between leaders: [`super::HaloWire`].
    pub const HALO: i32 = 3;
    /// Rank 0 → a leader: [`super::NodeCommand`].
    pub const NODE: i32 = 4;
    /// Any rank → rank 0: [`super::SignalWire`].
    pub const SIGNAL: i32 = 5;
}

/// A command for partition `part`'s worker on another node.
#[derive(Debug, serde::Serialize, serde::Deserialize)]
pub struct ToWorker {
    pub part: usize,
    pub command: Command,
}

/// A report of partition `part`'s worker on another node.
#[derive(Debug, serde::Serialize, serde::Deserialize)]
pub struct FromWorker<const D: usize> {
    pub part: usize,
    pub report: Report<D>,
}

/// A halo message for partition `to` from partition `from` on another node.
#[derive(Debug, serde::Serialize, serde::Deserialize)]
pub struct HaloWire {
    pub to: usize,
    pub from: usize,
    pub field: Option<HaloField>,
    pub step: u64,
    pub data: Vec<f64>,
}

/// Rank 0's orders to a node leader, whose main thread solves its own partition and
/// rings its node's solver ranks as rank 0 does on node 0.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum NodeCommand {
    /// The right-hand sides of `step` are in place: solve.
    Solve { step: u64 },
    /// The run is over (after `step` steps): release the node's solver ranks.
    Stop { step: u64 },
}

/// A signal that rank `rank` got, for rank 0.
#[derive(Debug, Clone, Copy, serde::Serialize, serde::Deserialize)]
pub struct SignalWire {
    pub rank: usize,
}

/// The bridge's communicator, shared by its threads.
pub struct Comm(SimpleCommunicator);

impl std::fmt::Debug for Comm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Comm(rank {} of {})", self.0.rank(), self.0.size())
    }
}

// SAFETY: a bridge exists only where MPI was initialised with MPI_THREAD_MULTIPLE
// (`eisph run` checks the level it was given before it makes one), under which any
// thread may call MPI on any communicator at any time.
unsafe impl Send for Comm {}
// SAFETY: as above; the handle itself is never changed after it is made.
unsafe impl Sync for Comm {}

impl Comm {
    /// A duplicate of `world` for the bridge (collective: every rank calls it).
    pub fn of(world: &SimpleCommunicator) -> Arc<Comm> {
        Arc::new(Comm(world.duplicate()))
    }

    /// Send `v` to `rank` with `tag` now, from the calling thread (a solver rank's signal).
    pub fn send<T: serde::Serialize>(&self, rank: usize, tag: i32, v: &T) {
        self.send_bytes(rank, tag, &encode(v));
    }

    fn send_bytes(&self, rank: usize, tag: i32, bytes: &[u8]) {
        self.0
            .process_at_rank(rank as i32)
            .send_with_tag(bytes, tag);
    }

    /// End the job from any thread (MPI_Abort), after saying why.
    fn abort(&self, why: &str) -> ! {
        crate::error::say(&format!(
            "rank {}: the link between nodes failed: {why}",
            self.0.rank()
        ));
        self.0.abort(70)
    }
}

fn encode<T: serde::Serialize>(v: &T) -> Vec<u8> {
    // Plain data into a growing buffer: postcard cannot fail on it.
    postcard::to_stdvec(v).unwrap_or_default()
}

/// What the uplink sends: (rank, tag, bytes); None stops it.
type Queued = Option<(usize, i32, Vec<u8>)>;

/// A handle on the uplink: what is handed to it is sent in order.
#[derive(Clone)]
pub struct Out {
    tx: Sender<Queued>,
}

/// The uplink's queue before its bridge starts ([`channel`]).
pub struct Pending(Receiver<Queued>);

/// The uplink's queue: handles on it may be given out before the bridge starts (the
/// halo links need one, and the bridge needs their queues).
pub fn channel() -> (Out, Pending) {
    let (tx, rx) = unbounded();
    (Out { tx }, Pending(rx))
}

impl Out {
    /// Send `v` to `rank` with `tag` (queued: the uplink sends it).
    pub fn send<T: serde::Serialize>(&self, rank: usize, tag: i32, v: &T) -> Result<(), RunError> {
        self.tx
            .send(Some((rank, tag, encode(v))))
            .map_err(|_| RunError::Internal("the link to the other nodes is closed".into()))
    }
}

/// Where the downlink puts what comes in.
pub struct Routes<const D: usize> {
    /// Commands for this node's workers, by partition.
    pub commands: HashMap<usize, Sender<Command>>,
    /// The workers' reports (rank 0).
    pub reports: Option<Sender<(usize, Report<D>)>>,
    /// Halo messages, by (to, from) partition.
    pub halos: HashMap<(usize, usize), Sender<HaloMsg>>,
    /// The node's orders (a leader other than rank 0).
    pub node: Option<Sender<NodeCommand>>,
    /// Rank 0: a signal from another rank is raised here as SIGUSR1 (a solver rank's
    /// forwarded signal on one node), so the same handler records it and stops the run.
    pub signals: bool,
}

impl<const D: usize> Default for Routes<D> {
    fn default() -> Self {
        Routes {
            commands: HashMap::new(),
            reports: None,
            halos: HashMap::new(),
            node: None,
            signals: false,
        }
    }
}

/// The uplink and downlink threads of this process.
pub struct Bridge {
    comm: Arc<Comm>,
    out: Out,
    stop: Arc<AtomicBool>,
    up: Option<std::thread::JoinHandle<()>>,
    down: Option<std::thread::JoinHandle<()>>,
}

impl Bridge {
    /// Start the two threads on `comm`: the uplink sends what `out`'s handles queue
    /// ([`channel`]), the downlink routes what comes in by `routes`.
    pub fn start<const D: usize>(
        comm: Arc<Comm>,
        (out, Pending(rx)): (Out, Pending),
        routes: Routes<D>,
    ) -> Result<Bridge, RunError> {
        let stop = Arc::new(AtomicBool::new(false));
        let spawn = |name: &str, f: Box<dyn FnOnce() + Send>| {
            std::thread::Builder::new()
                .name(name.into())
                .spawn(f)
                .map_err(|e| RunError::Internal(format!("cannot spawn the {name} thread: {e}")))
        };
        let up = {
            let comm = comm.clone();
            spawn("uplink", Box::new(move || uplink(&comm, rx)))?
        };
        let down = {
            let (comm, stop) = (comm.clone(), stop.clone());
            spawn("downlink", Box::new(move || downlink(&comm, &stop, routes)))?
        };
        Ok(Bridge {
            comm,
            out,
            stop,
            up: Some(up),
            down: Some(down),
        })
    }

    pub fn out(&self) -> Out {
        self.out.clone()
    }

    pub fn comm(&self) -> &Arc<Comm> {
        &self.comm
    }

    /// Send what is queued, then stop both threads. Messages that come after this are
    /// not received (none does in a run that ends as planned).
    pub fn close(mut self) {
        self.shut();
    }

    fn shut(&mut self) {
        let _ = self.out.tx.send(None);
        // The uplink first: everything queued is sent before the downlink stops.
        if let Some(t) = self.up.take() {
            let _ = t.join();
        }
        self.stop.store(true, Ordering::Release);
        if let Some(t) = self.down.take() {
            let _ = t.join();
        }
    }
}

impl Drop for Bridge {
    fn drop(&mut self) {
        self.shut();
    }
}

fn uplink(comm: &Comm, rx: Receiver<Queued>) {
    while let Ok(Some((rank, tag, bytes))) = rx.recv() {
        let _s = tracing::trace_span!("uplink", rank, tag, bytes = bytes.len()).entered();
        comm.send_bytes(rank, tag, &bytes);
    }
}

fn downlink<const D: usize>(comm: &Comm, stop: &AtomicBool, routes: Routes<D>) {
    let mut idle = Duration::from_micros(20);
    while !stop.load(Ordering::Acquire) {
        let Some(probed) = comm.0.any_process().immediate_matched_probe() else {
            std::thread::sleep(idle);
            idle = (idle * 2).min(Duration::from_millis(1));
            continue;
        };
        idle = Duration::from_micros(20);
        let (bytes, status) = probed.matched_receive_vec::<u8>();
        let from = status.source_rank();
        if let Err(why) = route(&routes, status.tag(), &bytes) {
            comm.abort(&format!(
                "a message from rank {from} (tag {}): {why}",
                status.tag()
            ));
        }
    }
}

/// Put one message where it belongs.
fn route<const D: usize>(r: &Routes<D>, tag: i32, bytes: &[u8]) -> Result<(), String> {
    fn decode<'a, T: serde::Deserialize<'a>>(b: &'a [u8]) -> Result<T, String> {
        postcard::from_bytes(b).map_err(|e| format!("unreadable: {e}"))
    }
    match tag {
        tag::COMMAND => {
            let m: ToWorker = decode(bytes)?;
            let to = r
                .commands
                .get(&m.part)
                .ok_or_else(|| format!("no worker of partition {} here", m.part))?;
            // A worker that has stopped has reported why: its command is not needed.
            let _ = to.send(m.command);
        }
        tag::REPORT => {
            let m: FromWorker<D> = decode(bytes)?;
            let to = r.reports.as_ref().ok_or("a report on a rank without MT")?;
            // An MT that has stopped is ending the job itself, with its own error.
            let _ = to.send((m.part, m.report));
        }
        tag::HALO => {
            let m: HaloWire = decode(bytes)?;
            let to = r
                .halos
                .get(&(m.to, m.from))
                .ok_or_else(|| format!("no halo of partition {} from {} here", m.to, m.from))?;
            // A worker that has stopped has reported why; the halo is not needed.
            let _ = to.send(HaloMsg {
                field: m.field,
                step: m.step,
                data: m.data,
                device: None,
            });
        }
        tag::NODE => {
            let m: NodeCommand = decode(bytes)?;
            let to = r
                .node
                .as_ref()
                .ok_or("a node order on a rank that is no leader")?;
            // A leader whose main thread has stopped is ending the job itself.
            let _ = to.send(m);
        }
        tag::SIGNAL => {
            let m: SignalWire = decode(bytes)?;
            if !r.signals {
                return Err(format!("rank {}'s signal on a rank other than 0", m.rank));
            }
            tracing::info!(rank = m.rank, "a signal from another rank");
            // SAFETY: raise has no memory preconditions; the process's handler (set at
            // start-up for SIGUSR1) sets its stop flag and records the signal.
            unsafe { libc::raise(libc::SIGUSR1) };
        }
        t => return Err(format!("unknown tag {t}")),
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// What crosses keeps every bit: NaN, infinities, the last digit of a double.
    #[test]
    fn messages_keep_every_bit() {
        let r: Report<2> = Report::Fields {
            u: [vec![0.1 + 0.2, f64::NAN], vec![f64::INFINITY, -0.0]],
            p: vec![1e-300, f64::MIN_POSITIVE / 3.0],
        };
        let b = encode(&FromWorker { part: 3, report: r });
        let back: FromWorker<2> = postcard::from_bytes(&b).unwrap();
        assert_eq!(back.part, 3);
        let Report::Fields { u, p } = back.report else {
            panic!("{:?}", back.report)
        };
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&u[0]), bits(&[0.1 + 0.2, f64::NAN]));
        assert_eq!(bits(&u[1]), bits(&[f64::INFINITY, -0.0]));
        assert_eq!(bits(&p), bits(&[1e-300, f64::MIN_POSITIVE / 3.0]));
        // A report of the wrong dimension is refused, not misread.
        assert!(postcard::from_bytes::<FromWorker<3>>(&b).is_err());
        let c = ToWorker {
            part: 1,
            command: Command::ErrorSums {
                t: 0.25,
                shift: [1.0 / 3.0, -2.0],
            },
        };
        let back: ToWorker = postcard::from_bytes(&encode(&c)).unwrap();
        assert_eq!(back.command, c.command);
    }

    #[test]
    fn messages_go_where_they_belong() {
        let (tx, rx) = unbounded();
        let (ht, hr) = unbounded();
        let mut r = Routes::<2>::default();
        r.commands.insert(4, tx);
        r.halos.insert((4, 3), ht);
        route(
            &r,
            tag::COMMAND,
            &encode(&ToWorker {
                part: 4,
                command: Command::Stop,
            }),
        )
        .unwrap();
        assert_eq!(rx.try_recv(), Ok(Command::Stop));
        let h = HaloWire {
            to: 4,
            from: 3,
            field: Some(HaloField::Pressure),
            step: 9,
            data: vec![1.5],
        };
        route(&r, tag::HALO, &encode(&h)).unwrap();
        let m = hr.try_recv().unwrap();
        assert_eq!(
            (m.field, m.step, m.data),
            (Some(HaloField::Pressure), 9, vec![1.5])
        );
        let stray = ToWorker {
            part: 5,
            command: Command::Stop,
        };
        assert!(
            route(&r, tag::COMMAND, &encode(&stray))
                .unwrap_err()
                .contains("partition 5")
        );
        assert!(route(&r, tag::REPORT, &[1, 2]).is_err());
        assert!(route(&r, tag::SIGNAL, &encode(&SignalWire { rank: 2 })).is_err());
        assert!(route(&r, 99, &[]).unwrap_err().contains("unknown tag"));
    }
}
