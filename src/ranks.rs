//! The ranks of a run across processes (issue 26): MPI through rsmpi when the build has the `mpi`
//! feature and the process was launched by `mpirun`, one rank otherwise. The solver talks to the
//! other ranks only through the few collectives here, each on plain f64 or u64 arrays.
//!
//! One rank with no `mpirun` behaves exactly as a build without MPI: every collective is the
//! identity. MPI is initialised once, in `main` ([`start`]), and finalised when its guard drops.

use anyhow::Result;
use std::sync::OnceLock;

/// This process's place among the ranks of the run.
pub struct Ranks {
    rank: usize,
    size: usize,
    #[cfg(feature = "mpi")]
    world: Option<mpi::topology::SimpleCommunicator>,
}

// SAFETY: the communicator is a handle that MPI allows any thread to use once MPI is initialised;
// the solver calls the collectives from the thread that runs the time loop, never from rayon's pool,
// so two calls are never in flight at once (MPI is initialised with MPI_THREAD_SINGLE semantics met).
#[cfg(feature = "mpi")]
unsafe impl Send for Ranks {}
#[cfg(feature = "mpi")]
unsafe impl Sync for Ranks {}

static WORLD: OnceLock<Ranks> = OnceLock::new();
const SINGLE: Ranks = Ranks {
    rank: 0,
    size: 1,
    #[cfg(feature = "mpi")]
    world: None,
};

/// The ranks of this process: those [`start`] found, or one rank.
pub fn world() -> &'static Ranks {
    WORLD.get().unwrap_or(&SINGLE)
}

/// Held by `main` for the whole run: MPI is finalised when it drops.
pub struct Session {
    #[cfg(feature = "mpi")]
    _universe: Option<mpi::environment::Universe>,
}

/// The number of ranks the launcher asked for (Open MPI's and MPICH's environment), if any.
pub fn launched_ranks() -> Option<usize> {
    ["OMPI_COMM_WORLD_SIZE", "PMI_SIZE"].iter().find_map(|v| std::env::var(v).ok()?.parse().ok())
}

/// This process's place among the ranks on its node (Open MPI's and MPICH's environment; 0 alone).
pub fn local_rank() -> usize {
    ["OMPI_COMM_WORLD_LOCAL_RANK", "MPI_LOCALRANKID"]
        .iter()
        .find_map(|v| std::env::var(v).ok()?.parse().ok())
        .unwrap_or(0)
}

/// Initialises MPI when the process was launched by `mpirun` (and this build has MPI); refuses a
/// launch of several ranks by a build without it, which would run the whole case once per rank.
pub fn start() -> Result<Session> {
    let launched = launched_ranks();
    #[cfg(feature = "mpi")]
    {
        if launched.is_some() {
            use mpi::traits::Communicator;
            let universe = mpi::initialize().ok_or_else(|| anyhow::anyhow!("MPI was initialised twice"))?;
            let world = universe.world();
            let ranks = Ranks { rank: world.rank() as usize, size: world.size() as usize, world: Some(world) };
            let _ = WORLD.set(ranks);
            return Ok(Session { _universe: Some(universe) });
        }
        Ok(Session { _universe: None })
    }
    #[cfg(not(feature = "mpi"))]
    {
        if let Some(n) = launched.filter(|&n| n > 1) {
            anyhow::bail!(
                "launched as one of {n} ranks, but this plumesph was built without MPI: every rank would run the whole case; build with `cargo build --release --features mpi` (needs Open MPI: apt-get install openmpi-bin libopenmpi-dev libclang-dev clang)"
            );
        }
        Ok(Session {})
    }
}

impl Ranks {
    pub fn rank(&self) -> usize {
        self.rank
    }

    pub fn size(&self) -> usize {
        self.size
    }

    pub fn is_root(&self) -> bool {
        self.rank == 0
    }

    pub fn is_parallel(&self) -> bool {
        self.size > 1
    }

    /// Element-wise maximum over the ranks (exact: the result does not depend on the order).
    pub fn max(&self, values: &mut [f64]) {
        #[cfg(feature = "mpi")]
        if let Some(w) = &self.world {
            use mpi::collective::{CommunicatorCollectives, SystemOperation};
            let local = values.to_vec();
            w.all_reduce_into(&local[..], values, SystemOperation::max());
        }
        let _ = values;
    }

    /// Every rank's `values` (the same length on each), in rank order.
    pub fn gather(&self, values: &[f64]) -> Vec<Vec<f64>> {
        #[cfg(feature = "mpi")]
        if let Some(w) = &self.world {
            use mpi::collective::CommunicatorCollectives;
            let mut all = vec![0.0; values.len() * self.size];
            w.all_gather_into(values, &mut all[..]);
            return all.chunks(values.len().max(1)).take(self.size).map(|c| c.to_vec()).collect();
        }
        vec![values.to_vec()]
    }

    /// Every rank's list (of any length), in rank order.
    pub fn gather_lists(&self, values: &[u64]) -> Vec<Vec<u64>> {
        let counts: Vec<f64> = self.gather(&[values.len() as f64]).into_iter().map(|c| c[0]).collect();
        #[cfg(feature = "mpi")]
        if let Some(w) = &self.world {
            use mpi::collective::CommunicatorCollectives;
            use mpi::datatype::PartitionMut;
            let counts: Vec<i32> = counts.iter().map(|&c| c as i32).collect();
            if counts.iter().all(|&c| c == 0) {
                // Most steps nothing crosses: the counts already say so, spare the second collective.
                return vec![Vec::new(); self.size];
            }
            let displs = offsets(&counts);
            let mut all = vec![0u64; counts.iter().sum::<i32>() as usize];
            {
                let mut partition = PartitionMut::new(&mut all[..], &counts[..], &displs[..]);
                w.all_gather_varcount_into(values, &mut partition);
            }
            return split(&all, &counts);
        }
        let _ = counts;
        vec![values.to_vec()]
    }

    /// Sends `to[r]` to rank r and returns what each rank sent this one, in rank order.
    pub fn exchange(&self, to: &[Vec<f64>]) -> Vec<Vec<f64>> {
        assert_eq!(to.len(), self.size, "one message per rank");
        let counts: Vec<usize> = to.iter().map(Vec::len).collect();
        let (mut all, mut from) = (Vec::new(), Vec::new());
        self.exchange_into(&to.concat(), &counts, &mut all, &mut from);
        let mut at = 0;
        from.iter()
            .map(|&c| {
                at += c;
                all[at - c..at].to_vec()
            })
            .collect()
    }

    /// The exchange on the caller's buffers, which it keeps from step to step: `send` holds the
    /// messages end to end in rank order, `send_counts[r]` values for rank r; `recv` receives what
    /// each rank sent this one, end to end in rank order, `recv_counts[r]` values from rank r.
    pub fn exchange_into(
        &self,
        send: &[f64],
        send_counts: &[usize],
        recv: &mut Vec<f64>,
        recv_counts: &mut Vec<usize>,
    ) {
        assert_eq!(send_counts.len(), self.size, "one message per rank");
        recv.clear();
        recv_counts.clear();
        #[cfg(feature = "mpi")]
        if let Some(w) = &self.world {
            use mpi::collective::CommunicatorCollectives;
            use mpi::datatype::{Partition, PartitionMut};
            let sent: Vec<i32> = send_counts.iter().map(|&c| c as i32).collect();
            let mut got = vec![0i32; self.size];
            w.all_to_all_into(&sent[..], &mut got[..]);
            let (send_displs, recv_displs) = (offsets(&sent), offsets(&got));
            recv.resize(got.iter().sum::<i32>() as usize, 0.0);
            {
                let out = Partition::new(send, &sent[..], &send_displs[..]);
                let mut into = PartitionMut::new(&mut recv[..], &got[..], &recv_displs[..]);
                w.all_to_all_varcount_into(&out, &mut into);
            }
            recv_counts.extend(got.iter().map(|&c| c as usize));
            return;
        }
        recv.extend_from_slice(send);
        recv_counts.extend_from_slice(send_counts);
    }

    /// Stops every rank (MPI_Abort) after this one's message: a rank that fails cannot leave the
    /// others waiting in a collective.
    pub fn abort(&self, code: i32) -> ! {
        #[cfg(feature = "mpi")]
        if let Some(w) = &self.world {
            use mpi::topology::Communicator;
            w.abort(code);
        }
        std::process::exit(code)
    }

    /// Waits for every rank.
    pub fn barrier(&self) {
        #[cfg(feature = "mpi")]
        if let Some(w) = &self.world {
            use mpi::collective::CommunicatorCollectives;
            w.barrier();
        }
    }
}

#[cfg(feature = "mpi")]
fn offsets(counts: &[i32]) -> Vec<i32> {
    counts
        .iter()
        .scan(0, |acc, &c| {
            let at = *acc;
            *acc += c;
            Some(at)
        })
        .collect()
}

#[cfg(feature = "mpi")]
fn split<X: Clone>(all: &[X], counts: &[i32]) -> Vec<Vec<X>> {
    let mut at = 0;
    counts
        .iter()
        .map(|&c| {
            let part = all[at..at + c as usize].to_vec();
            at += c as usize;
            part
        })
        .collect()
}
