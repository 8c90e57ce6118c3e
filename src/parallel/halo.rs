//! The halo exchange between worker threads (paper Fig. 5), through `crossbeam-channel`.
//!
//! For each field a step reads (u for step 1, u* for step 2, p for step 3):
//! 1. [`Links::post`]: pack my core rows that form each neighbour's halo and post them,
//!    as "my halo is ready", to that neighbour's queue;
//! 2. compute the core rows that read no halo ([`crate::parallel::partition::Part::inner`]);
//! 3. [`Links::receive`]: wait for each neighbour's message, whichever comes first, and
//!    copy it into my halo;
//! 4. compute the rows beside the halo.
//!
//! At start-up the halo's positions cross once the same way
//! ([`Links::exchange_positions`]); after that only fields move.
//!
//! A message carries its data (a packed copy), so a worker never touches a neighbour's
//! arrays at all; the only way into my halo is step 3. With `poison` on, the halo of the
//! field is filled with NaN before each transfer, so that a row that read its halo before
//! step 3 turns the run non-finite (the test of the protocol).
//!
//! Written with plain channels (one per direction and neighbour, bounded to two messages)
//! rather than a shared-buffer scheme: the copy out is a few planes of particles per step,
//! and it keeps the exchange free of `unsafe`.
//!
//! A neighbour on another node is reached over MPI ([`super::bridge`]): the message is
//! packed on the host (a device backend's halo is staged through it) and sent by the
//! node's uplink; the neighbour's downlink puts it into the receiver's queue, so that
//! steps 1–4 are the same on either side.

use crate::backend::{Backend, HaloField};
use crate::parallel::bridge::{HaloWire, Out, tag};
use crate::parallel::partition::{Decomposition, Part};
pub use crate::parallel::protocol::{BetweenNodes, HaloMsg};
use crossbeam_channel::{Receiver, Select, Sender, bounded, unbounded};
use std::collections::HashMap;
use std::ops::Range;
use std::time::{Duration, Instant};

/// Why an exchange failed.
#[derive(Debug, thiserror::Error)]
pub enum HaloError {
    #[error("partition {from} stopped before sending its {field:?} halo of step {step}")]
    Disconnected {
        from: usize,
        field: Option<HaloField>,
        step: u64,
    },
    #[error(
        "halo protocol violated: expected {expected:?} of step {step} from partition {from}, got {got:?} of step {got_step}"
    )]
    OutOfOrder {
        from: usize,
        expected: Option<HaloField>,
        step: u64,
        got: Option<HaloField>,
        got_step: u64,
    },
    /// The backend failed to pack, copy or unpack a halo.
    #[error("{0}")]
    Backend(#[from] crate::backend::BackendError),
}

/// Where my halo of a neighbour goes.
enum To {
    /// Its queue, in this process.
    Queue(Sender<HaloMsg>),
    /// Its node's leader (`rank`), over MPI.
    Node { out: Out, rank: usize },
}

struct Side {
    neighbour: usize,
    to: To,
    from: Receiver<HaloMsg>,
    /// My core rows that form the neighbour's halo.
    send: Range<usize>,
    /// My halo rows that mirror the neighbour's core.
    recv: Range<usize>,
}

/// A worker's two links (left, right).
pub struct Links {
    /// My partition.
    index: usize,
    sides: Vec<Side>,
    pub poison: bool,
    /// Time spent waiting for a neighbour's message in [`Links::receive`].
    pub waited: Duration,
    /// What crossed to and from other nodes.
    pub between: BetweenNodes,
}

/// The partitions' neighbours on other nodes: how to reach them.
pub struct OtherNodes<'a> {
    pub out: Out,
    /// The world rank of the leader holding partition k.
    pub leader_of: &'a dyn Fn(usize) -> usize,
}

/// The queues of the halos that come from other nodes, by (to, from) partition.
pub type FromOtherNodes = HashMap<(usize, usize), Sender<HaloMsg>>;

/// The links of every partition, in partition order (one node).
pub fn links(d: &Decomposition, poison: bool) -> Vec<Links> {
    node_links(d, 0..d.parts.len(), poison, None).0
}

/// The links of this node's partitions `mine`, in partition order, and the queues the
/// downlink fills with the halos of the neighbours on other nodes, by (to, from).
pub fn node_links(
    d: &Decomposition,
    mine: Range<usize>,
    poison: bool,
    others: Option<OtherNodes<'_>>,
) -> (Vec<Links>, FromOtherNodes) {
    let n = d.parts.len();
    // chan[k][0]: to k from its left neighbour; chan[k][1]: to k from its right neighbour.
    let mut tx: Vec<[Option<Sender<HaloMsg>>; 2]> = (0..n).map(|_| [None, None]).collect();
    let mut rx: Vec<[Option<Receiver<HaloMsg>>; 2]> = (0..n).map(|_| [None, None]).collect();
    for k in 0..n {
        for s in 0..2 {
            let (t, r) = bounded(2);
            tx[k][s] = Some(t);
            rx[k][s] = Some(r);
        }
    }
    let side = |me: &Part, other: &Part, to: To, from: Receiver<HaloMsg>| Side {
        neighbour: other.index,
        to,
        from,
        send: me.sent_to(other),
        recv: if other.index < me.index {
            me.left_local()
        } else {
            me.right_local()
        },
    };
    let mut remote = HashMap::new();
    // A neighbour j of k on another node: k sends to j's leader, and the downlink fills
    // k's queue from j (unbounded: the downlink never waits for a worker).
    let mut across = |k: usize, j: usize| -> (To, Receiver<HaloMsg>) {
        let o = others
            .as_ref()
            .expect("a neighbour outside this node has a node");
        let (t, r) = unbounded();
        remote.insert((k, j), t);
        let to = To::Node {
            out: o.out.clone(),
            rank: (o.leader_of)(j),
        };
        (to, r)
    };
    let mut out = Vec::with_capacity(mine.len());
    for k in mine.clone() {
        let me = &d.parts[k];
        let mut sides = Vec::new();
        if k > 0 {
            // I send to k−1's "from right" queue and read my "from left" one.
            let (to, from) = if mine.contains(&(k - 1)) {
                let to = To::Queue(tx[k - 1][1].clone().expect("made above"));
                (to, rx[k][0].take().expect("made above"))
            } else {
                across(k, k - 1)
            };
            sides.push(side(me, &d.parts[k - 1], to, from));
        }
        if k + 1 < n {
            let (to, from) = if mine.contains(&(k + 1)) {
                let to = To::Queue(tx[k + 1][0].clone().expect("made above"));
                (to, rx[k][1].take().expect("made above"))
            } else {
                across(k, k + 1)
            };
            sides.push(side(me, &d.parts[k + 1], to, from));
        }
        out.push(Links {
            index: k,
            sides,
            poison,
            waited: Duration::ZERO,
            between: BetweenNodes::default(),
        });
    }
    (out, remote)
}

impl Links {
    /// Fill the halo of `f` with NaN when poisoning is on (before a transfer).
    pub fn poison<const D: usize, B: Backend<D>>(
        &self,
        be: &mut B,
        f: HaloField,
    ) -> Result<(), HaloError> {
        if !self.poison {
            return Ok(());
        }
        for s in &self.sides {
            let nan = vec![f64::NAN; s.recv.len() * f.width(D)];
            be.unpack(f, s.recv.clone(), &nan)?;
        }
        Ok(())
    }

    /// Post my halo of `f` to each neighbour ("my halo is ready"): on a device backend
    /// where it lies (the neighbour copies it device to device), else a packed copy.
    pub fn post<const D: usize, B: Backend<D>>(
        &mut self,
        be: &mut B,
        f: HaloField,
        step: u64,
    ) -> Result<(), HaloError> {
        self.post_with(Some(f), step, f.width(D), |r, out, host| {
            // A halo for another node is packed on the host (staged, on a device).
            let dev = if host {
                None
            } else {
                be.post_device(f, r.clone())?
            };
            if dev.is_none() {
                be.pack(f, r, out)?;
            }
            Ok(dev)
        })
    }

    /// Post to each side what `pack` makes of my rows for it (`host`: the side is on
    /// another node, so the data must be on the host).
    fn post_with(
        &mut self,
        f: Option<HaloField>,
        step: u64,
        width: usize,
        mut pack: impl FnMut(
            Range<usize>,
            &mut Vec<f64>,
            bool,
        ) -> Result<Option<crate::backend::DeviceSource>, HaloError>,
    ) -> Result<(), HaloError> {
        let me = self.index;
        for s in &self.sides {
            let mut data = Vec::with_capacity(s.send.len() * width);
            let gone = || HaloError::Disconnected {
                from: s.neighbour,
                field: f,
                step,
            };
            match &s.to {
                To::Queue(q) => {
                    let device = pack(s.send.clone(), &mut data, false)?;
                    q.send(HaloMsg {
                        field: f,
                        step,
                        data,
                        device,
                    })
                    .map_err(|_| gone())?;
                }
                To::Node { out, rank } => {
                    pack(s.send.clone(), &mut data, true)?;
                    self.between.messages_sent += 1;
                    self.between.bytes_sent += 8 * data.len() as u64;
                    let m = HaloWire {
                        to: s.neighbour,
                        from: me,
                        field: f,
                        step,
                        data,
                    };
                    out.send(*rank, tag::HALO, &m).map_err(|_| gone())?;
                }
            }
        }
        Ok(())
    }

    /// Start-up: the positions of my halo cross once, from the neighbours' cores. The
    /// halo's positions are NaN until they arrive.
    pub fn exchange_positions<const D: usize>(
        &mut self,
        lat: &mut crate::lattice::Lattice<D>,
    ) -> Result<(), HaloError> {
        for s in &self.sides {
            for a in 0..D {
                lat.pos[a][s.recv.clone()].fill(f64::NAN);
            }
        }
        {
            let pos = &lat.pos;
            self.post_with(None, 0, D, |r, out, _| {
                for c in pos.iter() {
                    out.extend_from_slice(&c[r.clone()]);
                }
                Ok(None)
            })?;
        }
        self.receive_with(None, 0, |r, msg| {
            let data = &msg.data;
            let n = r.len();
            for (a, c) in lat.pos.iter_mut().enumerate() {
                c[r.clone()].copy_from_slice(&data[a * n..(a + 1) * n]);
            }
            Ok(())
        })
    }

    /// Wait for each neighbour's `f` of `step`, in arrival order, and copy it into my halo.
    pub fn receive<const D: usize, B: Backend<D>>(
        &mut self,
        be: &mut B,
        f: HaloField,
        step: u64,
    ) -> Result<(), HaloError> {
        self.receive_with(Some(f), step, |r, msg| {
            match &msg.device {
                Some(src) => be.receive_device(f, r, src)?,
                None => be.unpack(f, r, &msg.data)?,
            }
            Ok(())
        })
    }

    fn receive_with(
        &mut self,
        f: Option<HaloField>,
        step: u64,
        mut unpack: impl FnMut(Range<usize>, &HaloMsg) -> Result<(), HaloError>,
    ) -> Result<(), HaloError> {
        let mut pending: Vec<usize> = (0..self.sides.len()).collect();
        while !pending.is_empty() {
            let mut sel = Select::new();
            for &i in &pending {
                sel.recv(&self.sides[i].from);
            }
            let t0 = Instant::now();
            let op = sel.select();
            let waited = t0.elapsed();
            self.waited += waited;
            let i = pending[op.index()];
            let s = &self.sides[i];
            if matches!(s.to, To::Node { .. }) {
                self.between.wait_seconds += waited.as_secs_f64();
            }
            let msg = op.recv(&s.from).map_err(|_| HaloError::Disconnected {
                from: s.neighbour,
                field: f,
                step,
            })?;
            let wrong_size = match &msg.device {
                Some(d) => d.rows != s.recv.len(),
                None => msg.data.len() % s.recv.len().max(1) != 0,
            };
            if msg.field != f || msg.step != step || wrong_size {
                return Err(HaloError::OutOfOrder {
                    from: s.neighbour,
                    expected: f,
                    step,
                    got: msg.field,
                    got_step: msg.step,
                });
            }
            unpack(s.recv.clone(), &msg)?;
            pending.retain(|&p| p != i);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::cpu::CpuBackend;
    use crate::bc::Boundaries;
    use crate::lattice::{Kind, Lattice};
    use crate::neighbours::Neighbours;
    use crate::operators::Sph;
    use crate::ppe::Ppe;
    use crate::profile::{CoefficientStorage, GradientCorrection};
    use crate::test_support::tg_flow;

    /// Step 1 on two partitions with poisoned halos: in protocol order u* is finite; with
    /// the rows beside the halo computed before the copy, the poison shows. So the
    /// poisoning test of the whole run (tests/partitions.rs) can fail.
    #[test]
    fn poisoned_halo_exposes_a_read_before_the_copy() {
        let (dp, hr) = (0.05, 2f64.sqrt());
        let support = 2.0 * hr * dp;
        let global = Lattice::<2>::new(dp, [20, 20], 3);
        let dec = Decomposition::new(&global, support, 2).unwrap();
        let flow = tg_flow();
        let lats: Vec<Lattice<2>> = dec
            .parts
            .iter()
            .map(|p| global.restrict(&p.order(), p.owned()).unwrap())
            .collect();
        let nbs: Vec<Neighbours> = lats.iter().map(|l| Neighbours::build(l, support)).collect();
        let sphs: Vec<Sph<'_, 2>> = lats
            .iter()
            .zip(&nbs)
            .map(|(l, nb)| {
                Sph::new(
                    l,
                    nb,
                    hr * dp,
                    CoefficientStorage::Stored,
                    GradientCorrection::None,
                )
            })
            .collect();
        let bnds: Vec<Boundaries> = lats.iter().map(|l| Boundaries::new(&flow, l)).collect();
        let ppes: Vec<Ppe> = sphs
            .iter()
            .zip(&bnds)
            .map(|(s, b)| Ppe::assemble(s, b, &flow, None, None))
            .collect();
        for in_order in [true, false] {
            let mut links = links(&dec, true);
            let mut bes: Vec<CpuBackend<'_, 2>> = (0..2)
                .map(|k| {
                    let (u, p) = flow.initial_fields(&lats[k]);
                    let owned = lats[k].owned;
                    CpuBackend::new(
                        &sphs[k],
                        &bnds[k],
                        flow,
                        &ppes[k],
                        [0.0; 2],
                        u,
                        p,
                        vec![0.0; owned],
                    )
                })
                .collect();
            for k in 0..2 {
                links[k].poison(&mut bes[k], HaloField::Velocity).unwrap();
                links[k].post(&mut bes[k], HaloField::Velocity, 0).unwrap();
            }
            for k in 0..2 {
                let part = &dec.parts[k];
                let [b0, b1] = part.boundary_rows();
                bes[k]
                    .intermediate_velocity(1e-3, 0.0, part.inner.clone())
                    .unwrap();
                if !in_order {
                    bes[k].intermediate_velocity(1e-3, 0.0, b0.clone()).unwrap();
                    bes[k].intermediate_velocity(1e-3, 0.0, b1.clone()).unwrap();
                }
                links[k]
                    .receive(&mut bes[k], HaloField::Velocity, 0)
                    .unwrap();
                if in_order {
                    bes[k].intermediate_velocity(1e-3, 0.0, b0).unwrap();
                    bes[k].intermediate_velocity(1e-3, 0.0, b1).unwrap();
                }
            }
            let finite = (0..2).all(|k| {
                (0..lats[k].owned)
                    .filter(|&i| lats[k].kind[i] == Kind::Fluid)
                    .all(|i| bes[k].ustar[0][i].is_finite() && bes[k].ustar[1][i].is_finite())
            });
            assert_eq!(finite, in_order, "in protocol order: {in_order}");
        }
    }
}
