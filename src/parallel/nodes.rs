//! Which ranks of the job share a node: `MPI_Comm_split_type(MPI_COMM_TYPE_SHARED)`, each
//! node's lowest rank its leader, the nodes numbered in the order of their leaders.
//!
//! Each node's leader holds the partitions of its node's ranks (a run of contiguous slabs
//! of the global decomposition) on its worker threads and hands its node's solver ranks
//! their handles; rank 0, the leader of node 0, keeps the time loop. What crosses between
//! nodes goes over MPI ([`super::bridge`]), which needs `MPI_THREAD_MULTIPLE`: a job on
//! several nodes whose MPI does not give it is refused at start-up, with the nodes named.
//!
//! [`PRETEND_NODES`] is a testing aid: `EISPH_PRETEND_NODES=k` splits the job's ranks into
//! k pretend nodes of contiguous ranks (as a host file with k hosts would), so that what
//! depends on the node layout is tested on one machine.

use crate::error::RunError;
use mpi::collective::{CommunicatorCollectives, Root};
use mpi::topology::{Communicator, SimpleCommunicator};
use std::sync::Arc;

/// A job on several nodes: its nodes, and the communicator of what crosses between them.
#[derive(Debug)]
pub struct Job {
    pub nodes: Nodes,
    pub comm: Arc<super::bridge::Comm>,
}

/// The environment variable that splits one host into pretend nodes (a testing aid).
pub const PRETEND_NODES: &str = "EISPH_PRETEND_NODES";

/// The job's ranks by node.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Nodes {
    /// The node of each rank (0, 1, …, in the order of the nodes' leaders).
    pub node_of: Vec<usize>,
    /// Each node's host (MPI's processor name of its leader).
    pub hosts: Vec<String>,
    /// Whether the nodes are [`PRETEND_NODES`]' pretend ones.
    pub pretend: bool,
}

impl Nodes {
    /// The nodes of `world` (collective: every rank calls it). An unreadable
    /// [`PRETEND_NODES`] is the user's error, named.
    pub fn of(world: &SimpleCommunicator) -> Result<Nodes, RunError> {
        let size = world.size() as usize;
        let host = mpi::environment::processor_name().unwrap_or_default();
        let pretend = pretend_count(std::env::var(PRETEND_NODES).ok().as_deref(), size)?;
        // Each rank's node leader: the world rank of rank 0 of its shared-memory
        // communicator, gathered so that every rank knows every rank's node.
        let local = world.split_shared(world.rank());
        let mut leader = world.rank();
        local.process_at_rank(0).broadcast_into(&mut leader);
        let mut leaders = vec![0i32; size];
        world.all_gather_into(&leader, &mut leaders[..]);
        let mut nodes = match pretend {
            Some(k) => Nodes::pretend(size, k),
            None => Nodes::from_leaders(&leaders),
        };
        // The hosts: each node's leader's name, gathered as fixed-width bytes.
        const W: usize = 256;
        let mut mine = [0u8; W];
        for (m, b) in mine.iter_mut().zip(host.bytes()) {
            *m = b;
        }
        let mut all = vec![0u8; W * size];
        world.all_gather_into(&mine[..], &mut all[..]);
        let name = |r: usize| {
            let b = &all[r * W..(r + 1) * W];
            let end = b.iter().position(|&c| c == 0).unwrap_or(W);
            String::from_utf8_lossy(&b[..end]).into_owned()
        };
        nodes.hosts = (0..nodes.count())
            .map(|n| name(nodes.ranks(n).start))
            .collect();
        Ok(nodes)
    }

    /// Nodes from each rank's leader (the lowest world rank on its node).
    pub fn from_leaders(leaders: &[i32]) -> Nodes {
        let mut order: Vec<i32> = Vec::new();
        let node_of = leaders
            .iter()
            .map(|l| match order.iter().position(|o| o == l) {
                Some(n) => n,
                None => {
                    order.push(*l);
                    order.len() - 1
                }
            })
            .collect();
        Nodes {
            node_of,
            hosts: Vec::new(),
            pretend: false,
        }
    }

    /// `size` ranks as `k` pretend nodes of contiguous ranks, the first `size % k` one
    /// rank larger.
    pub fn pretend(size: usize, k: usize) -> Nodes {
        let node_of = (0..size)
            .map(|r| {
                let (base, extra) = (size / k, size % k);
                let big = extra * (base + 1);
                if r < big {
                    r / (base + 1)
                } else {
                    extra + (r - big) / base
                }
            })
            .collect();
        Nodes {
            node_of,
            hosts: Vec::new(),
            pretend: true,
        }
    }

    pub fn count(&self) -> usize {
        self.node_of.iter().max().map_or(0, |m| m + 1)
    }

    /// The ranks of node `n`, contiguous where the launch placed them so (by slot, the
    /// default of mpirun and srun); otherwise from its lowest rank to its highest.
    pub fn ranks(&self, n: usize) -> std::ops::Range<usize> {
        let first = self.node_of.iter().position(|&m| m == n).unwrap_or(0);
        let last = self.node_of.iter().rposition(|&m| m == n).unwrap_or(first);
        first..last + 1
    }

    /// The world rank of the leader of partition (rank) k's node.
    pub fn leader_of(&self, k: usize) -> usize {
        self.ranks(self.node_of[k]).start
    }

    /// Each node's leader, in node order.
    pub fn leaders(&self) -> Vec<usize> {
        (0..self.count()).map(|n| self.ranks(n).start).collect()
    }

    /// Whether `rank` leads its node.
    pub fn is_leader(&self, rank: usize) -> bool {
        self.leader_of(rank) == rank
    }

    /// The nodes, as the start-up line says them: "2 nodes (ranks 0–1 on a; 2–3 on b)".
    pub fn describe(&self) -> String {
        let list = (0..self.count())
            .map(|n| {
                let r = self.ranks(n);
                let ranks = if r.len() == 1 {
                    format!("rank {}", r.start)
                } else {
                    format!("ranks {}–{}", r.start, r.end - 1)
                };
                match self.hosts.get(n).filter(|h| !h.is_empty()) {
                    Some(h) => format!("node {n}: {ranks} on {h}"),
                    None => format!("node {n}: {ranks}"),
                }
            })
            .collect::<Vec<_>>()
            .join("; ");
        let how = if self.pretend {
            format!(", pretend nodes as {PRETEND_NODES} asks")
        } else {
            String::new()
        };
        format!("{} nodes ({list}{how})", self.count())
    }

    /// The refusal of a job on several nodes whose MPI does not let several threads call
    /// it (`threading`: the level MPI gave); None on one node or where it does.
    pub fn refuse_several(&self, threading: mpi::Threading) -> Option<RunError> {
        if self.count() <= 1 || threading == mpi::Threading::Multiple {
            return None;
        }
        Some(RunError::Usage(format!(
            "this job's {} ranks are on {}, and MPI gave the thread level {threading:?}: \
             between nodes eisph's threads send and receive over MPI themselves, which needs \
             MPI_THREAD_MULTIPLE (an Open MPI built with it, as Debian's and Ubuntu's are); \
             or start every rank on one host, e.g. `mpirun --host HOST:{} …`",
            self.node_of.len(),
            self.describe(),
            self.node_of.len()
        )))
    }
}

/// [`PRETEND_NODES`]' count, checked: 1 ..= the ranks; None where it is not set.
fn pretend_count(v: Option<&str>, size: usize) -> Result<Option<usize>, RunError> {
    let Some(v) = v else {
        return Ok(None);
    };
    match v.trim().parse::<usize>() {
        Ok(k) if (1..=size).contains(&k) => Ok(Some(k)),
        _ => Err(RunError::Usage(format!(
            "{PRETEND_NODES}: a count of pretend nodes from 1 to the job's {size} rank(s), \
             got {v:?}"
        ))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pretend_nodes_are_contiguous_slabs_of_ranks() {
        let n = Nodes::pretend(4, 2);
        assert_eq!(n.node_of, vec![0, 0, 1, 1]);
        assert_eq!((n.count(), n.ranks(1)), (2, 2..4));
        assert_eq!(Nodes::pretend(3, 3).node_of, vec![0, 1, 2]);
        assert_eq!(Nodes::pretend(5, 2).node_of, vec![0, 0, 0, 1, 1]);
        assert_eq!(Nodes::pretend(7, 3).node_of, vec![0, 0, 0, 1, 1, 2, 2]);
        assert_eq!(Nodes::pretend(2, 1).count(), 1);
    }

    #[test]
    fn nodes_follow_their_leaders_in_rank_order() {
        let n = Nodes::from_leaders(&[0, 0, 2, 2, 0]);
        assert_eq!(n.node_of, vec![0, 0, 1, 1, 0]);
        assert_eq!(n.ranks(0), 0..5);
        let single = Nodes::from_leaders(&[0, 0, 0]);
        assert!(single.refuse_several(mpi::Threading::Funneled).is_none());
        let n = Nodes::pretend(5, 2);
        assert_eq!(n.leaders(), vec![0, 3]);
        assert_eq!((n.leader_of(2), n.leader_of(4)), (0, 3));
        assert!(n.is_leader(3) && !n.is_leader(4));
    }

    #[test]
    fn several_nodes_without_thread_multiple_are_refused_with_the_nodes_named() {
        let mut n = Nodes::from_leaders(&[0, 0, 2, 2]);
        n.hosts = vec!["a".into(), "b".into()];
        assert!(n.refuse_several(mpi::Threading::Multiple).is_none());
        let e = n.refuse_several(mpi::Threading::Serialized).unwrap();
        assert_eq!(e.exit_code(), 2);
        let t = e.to_string();
        assert!(t.contains("4 ranks are on 2 nodes"), "{t}");
        assert!(
            t.contains("node 0: ranks 0–1 on a; node 1: ranks 2–3 on b"),
            "{t}"
        );
        assert!(t.contains("MPI_THREAD_MULTIPLE"), "{t}");
        let t = Nodes::pretend(3, 3).describe();
        assert!(
            t.contains("node 2: rank 2") && t.contains(PRETEND_NODES),
            "{t}"
        );
    }

    #[test]
    fn a_pretend_count_is_checked() {
        assert_eq!(pretend_count(None, 4).unwrap(), None);
        assert_eq!(pretend_count(Some("2"), 4).unwrap(), Some(2));
        for bad in ["0", "5", "two", "-1", ""] {
            let e = pretend_count(Some(bad), 4).unwrap_err();
            assert_eq!(e.exit_code(), 2);
            assert!(e.to_string().contains(PRETEND_NODES), "{e}");
        }
    }
}
