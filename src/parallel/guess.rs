//! GMRES's initial guess for each step's PPE solve (`solver.initial_guess`): the last
//! step's pressure, or its extrapolation from the last solutions, `linear` 2pⁿ − pⁿ⁻¹ or
//! `quadratic` 3pⁿ − 3pⁿ⁻¹ + pⁿ⁻², written over this rank's owned pressure rows in place
//! just before the solve (host rows here, device rows by cuda/guess.cu's
//! `extrapolate_guess`, the same formula). The history is this rank's own: the first
//! solves of a run, or of a resumed run, use what history there is (the previous pressure,
//! then a linear guess).

use crate::backend::cuda::device::{Args, CudaError, DevBuf, Gpu, Stream};
use crate::profile::InitialGuess;
use std::sync::Arc;

/// The guess from `p` = pⁿ and the history `h1` = pⁿ⁻¹, `h2` = pⁿ⁻², in place, with
/// `order` earlier solutions (0: p is left as it is), the history shifted by one.
pub fn extrapolate(order: usize, p: &mut [f64], h1: &mut [f64], h2: &mut [f64]) {
    for ((p, h1), h2) in p.iter_mut().zip(h1.iter_mut()).zip(h2.iter_mut()) {
        let t = *p;
        match order {
            0 => {}
            1 => *p = 2.0 * t - *h1,
            _ => *p = 3.0 * t - 3.0 * *h1 + *h2,
        }
        *h2 = *h1;
        *h1 = t;
    }
}

/// One rank's history of solutions and the order of its guess.
pub struct Guess {
    order: usize,
    /// Solutions recorded so far (at most `order`).
    have: usize,
    host: Option<[Vec<f64>; 2]>,
    device: Option<([DevBuf<f64>; 2], Stream)>,
    gpu: Option<Arc<Gpu>>,
}

impl Guess {
    /// `gpu`: the GPU that holds the pressure where hypre solves in device memory.
    pub fn new(g: InitialGuess, gpu: Option<Arc<Gpu>>) -> Self {
        Guess {
            order: g.order(),
            have: 0,
            host: None,
            device: None,
            gpu,
        }
    }

    /// The order this solve's guess can have, and the history grown by one.
    fn next_order(&mut self) -> usize {
        let k = self.have.min(self.order);
        self.have = (self.have + 1).min(self.order);
        k
    }

    /// Make the guess in the host rows `p` (holding the last solution).
    pub fn host(&mut self, p: &mut [f64]) {
        if self.order == 0 {
            return;
        }
        let k = self.next_order();
        let [h1, h2] = self
            .host
            .get_or_insert_with(|| [vec![0.0; p.len()], vec![0.0; p.len()]]);
        extrapolate(k, p, h1, h2);
    }

    /// Make the guess in the `n` device rows at `p` (holding the last solution), on this
    /// guess's GPU, and wait for it.
    ///
    /// # Safety
    /// `p` is a live device allocation of at least `n` doubles in the GPU's context, not
    /// written by anyone else during the call.
    pub unsafe fn device(&mut self, p: u64, n: usize) -> Result<(), CudaError> {
        if self.order == 0 {
            return Ok(());
        }
        let gpu = self
            .gpu
            .clone()
            .ok_or_else(|| CudaError("a device guess without a GPU".into()))?;
        if self.device.is_none() {
            self.device = Some(([DevBuf::zeros(n)?, DevBuf::zeros(n)?], Stream::new()?));
        }
        let k = self.next_order();
        let ([h1, h2], s) = self.device.as_ref().expect("allocated above");
        let args = Args::new()
            .ptr::<f64>(p)
            .buf(h1)
            .buf(h2)
            .val(k as i32)
            .val(n as i64);
        // SAFETY: p holds n doubles (caller), h1 and h2 n each.
        unsafe { gpu.launch(s, "extrapolate_guess", n, args)? };
        s.synchronize()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A pressure linear in time is guessed exactly by `linear` once it has one earlier
    /// solution, a quadratic one by `quadratic` once it has two; before that the guess uses
    /// what history there is.
    #[test]
    fn extrapolation_is_exact_for_polynomials_in_time() {
        let p_at = |k: f64, q: f64| vec![1.0 + 0.5 * k + q * k * k, -2.0 + 3.0 * k];
        for (g, q) in [(InitialGuess::Linear, 0.0), (InitialGuess::Quadratic, 0.25)] {
            let mut guess = Guess::new(g, None);
            for k in 0..6 {
                let mut p = p_at(k as f64, q);
                guess.host(&mut p);
                let exact = p_at(k as f64 + 1.0, q);
                let err = (p[0] - exact[0]).abs() + (p[1] - exact[1]).abs();
                if k >= g.order() {
                    assert!(err < 1e-12, "{g:?} at step {k}: {p:?} against {exact:?}");
                } else if k == 0 {
                    assert_eq!(
                        p,
                        p_at(0.0, q),
                        "{g:?}: no history yet, the previous pressure"
                    );
                }
            }
        }
        // The quadratic guess of a quadratic history is not linear's.
        let (mut p, mut h1, mut h2) = (vec![4.0], vec![1.0], vec![0.0]);
        extrapolate(2, &mut p, &mut h1, &mut h2);
        assert_eq!((p[0], h1[0], h2[0]), (9.0, 4.0, 1.0));
        let mut prev = Guess::new(InitialGuess::Previous, None);
        let mut p = vec![3.0];
        prev.host(&mut p);
        assert_eq!(p, [3.0]);
    }
}
