//! [`RbfNetwork`]: the Gaussian radial-basis-function network f̂(x) = Ŵᵀ H(x) of the paper
//! (eqs. 22–27) and its adaptive law, integrated exactly each cycle.
//!
//! - Input x (dimension `d`, 5n for the control law: [e, ė, q_d, q̇_d, q̈_d]) is divided by a
//!   per-component scale before the Gaussian, so every component counts about equally.
//! - Node j: h_j = exp(−‖x/s − c_j‖² / (2σ²)), with the centres c_j in scaled units.
//! - Output f̂ = Ŵᵀ H (n values), Ŵ is m × n, preallocated at construction (flat, one output's
//!   weights contiguous, so the per-cycle loops vectorise).
//! - Adaptive law (eq. 27, with a per-joint gain Γ on the right): Ŵ̇ = F H rᵀ Γ − K F ‖r‖ Ŵ Γ.
//!   Over one cycle of length T with H and r held, each column obeys ẇ = −a w + b with
//!   a = K γ_i ‖r‖, b = γ_i r_i H, whose exact solution w(T) = e^{−aT} w(0) + (1 − e^{−aT})/a · b
//!   never diverges, whatever a T (forward Euler does once a T > 2).
//! - After the update ‖Ŵ‖_F is scaled back onto `weight_bound` if it exceeds it.
//! - Prepared tail ([`RbfNetwork::set_split`], [`RbfNetwork::prepare_tail`]): the input's last
//!   components may be known a cycle ahead (the control law's setpoint part [q_d, q̇_d, q̈_d]
//!   is sampled at the next state's time before that state exists). Node j's activation is
//!   then the product of a tail factor exp(−‖x_t/s − c_jt‖² / 2σ²), computed ahead off the
//!   loop's critical path, and a head factor over the rest. When every centre has the same
//!   head (centres on the trajectory all have e = ė = 0) the head factor is one exponential
//!   for all nodes. [`RbfNetwork::evaluate`] uses a prepared tail only if its input's tail is
//!   bit for bit the prepared one, and otherwise computes the factors itself in the same
//!   order, so a prepared and an unprepared evaluation agree bit for bit.
//!
//! Nothing here allocates after [`RbfNetwork::new`].
//!
//! # Examples
//!
//! ```
//! use arm_controller::network::RbfNetwork;
//! let mut net = RbfNetwork::new(2, 1, 8, 1.0, &[1.0, 1.0]);
//! net.set_grid(3);
//! net.evaluate(&[0.2, -0.1]);
//! let before = net.output(0);
//! net.adapt(&[1.0], &[1.0], 0.0, 1e-3, &[false]);
//! assert!(net.output(0) > before);
//! ```

/// A Gaussian RBF network with `m` active nodes (capacity `max_nodes`), `d` inputs and `n`
/// outputs.
///
/// Storage is flat and contiguous so that the per-cycle loops vectorise: node j's centre is
/// `centres[j·d .. (j+1)·d]`, output i's weights are `weights[i·max_nodes ..][..m]`.
#[derive(Debug, Clone)]
pub struct RbfNetwork {
    d: usize,
    n: usize,
    m: usize,
    max_nodes: usize,
    /// Centres, scaled units (max_nodes × d, node-major).
    centres: Vec<f64>,
    /// Weights Ŵ, N·m per unit activation (n × max_nodes, output-major; entries past `m` stay
    /// zero).
    weights: Vec<f64>,
    /// Activations H of the last [`Self::evaluate`] (length max_nodes).
    h: Vec<f64>,
    /// The last scaled input (length d).
    xs: Vec<f64>,
    /// 1 / scale per input component.
    inv_scale: Vec<f64>,
    /// −1 / (2σ²).
    neg_inv_two_sigma_sq: f64,
    sigma: f64,
    weight_bound: f64,
    /// Input components `[..split]` are the head, `[split..]` the tail (`split == d`: no tail).
    split: usize,
    /// Every active centre has the same head.
    shared_head: bool,
    /// The tail the factors below were computed for, unscaled (length d − split).
    tail_x: Vec<f64>,
    /// Per node, the tail factor for `tail_x` (length max_nodes).
    tail_factor: Vec<f64>,
    /// `tail_x` and `tail_factor` hold a prepared tail.
    tail_ready: bool,
}

/// Σ (a_k − b_k)², with four partial sums so that the loop vectorises.
#[inline]
fn squared_distance(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0; 4];
    let (a4, b4) = (a.chunks_exact(4), b.chunks_exact(4));
    let (ra, rb) = (a4.remainder(), b4.remainder());
    for (x, y) in a4.zip(b4) {
        for k in 0..4 {
            let d = x[k] - y[k];
            acc[k] += d * d;
        }
    }
    let mut tail = 0.0;
    for (x, y) in ra.iter().zip(rb) {
        tail += (x - y) * (x - y);
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

/// Σ a_k b_k, with four partial sums so that the loop vectorises.
#[inline]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0; 4];
    let (a4, b4) = (a.chunks_exact(4), b.chunks_exact(4));
    let (ra, rb) = (a4.remainder(), b4.remainder());
    for (x, y) in a4.zip(b4) {
        for k in 0..4 {
            acc[k] += x[k] * y[k];
        }
    }
    let mut tail = 0.0;
    for (x, y) in ra.iter().zip(rb) {
        tail += x * y;
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

impl RbfNetwork {
    /// A network of `d` inputs and `n` outputs with room for `max_nodes` nodes, width `sigma`
    /// (scaled units) and the given input scales (length `d`, each > 0). It starts with no
    /// active node (output 0): place centres with [`Self::set_grid`] or [`Self::set_centres`].
    pub fn new(d: usize, n: usize, max_nodes: usize, sigma: f64, scale: &[f64]) -> Self {
        assert_eq!(scale.len(), d, "one scale per input");
        assert!(sigma > 0.0 && max_nodes > 0);
        let mut net = RbfNetwork {
            d,
            n,
            m: 0,
            max_nodes,
            centres: vec![0.0; d * max_nodes],
            weights: vec![0.0; n * max_nodes],
            h: vec![0.0; max_nodes],
            xs: vec![0.0; d],
            inv_scale: vec![1.0; d],
            neg_inv_two_sigma_sq: -1.0 / (2.0 * sigma * sigma),
            sigma,
            weight_bound: f64::INFINITY,
            split: d,
            shared_head: false,
            tail_x: vec![0.0; d],
            tail_factor: vec![1.0; max_nodes],
            tail_ready: false,
        };
        net.set_scale(scale);
        net
    }

    /// Makes the input components `[split..]` a tail that [`Self::prepare_tail`] can compute
    /// ahead (`split` = d: none, the default). Changes the activations' rounding, not their
    /// values: exp(a + b) becomes exp(a)·exp(b).
    pub fn set_split(&mut self, split: usize) {
        assert!(split <= self.d, "the split is an input index");
        self.split = split;
        self.tail_ready = false;
        self.update_shared_head();
    }

    /// Computes the tail factors for an input whose components `[split..]` will be `tail`
    /// (unscaled, length d − split), for the next [`Self::evaluate`]. Allocation-free.
    pub fn prepare_tail(&mut self, tail: &[f64]) {
        let split = self.split;
        assert_eq!(tail.len(), self.d - split, "one value per tail component");
        self.tail_x[..tail.len()].copy_from_slice(tail);
        for (xs, (x, inv)) in self.xs[split..]
            .iter_mut()
            .zip(tail.iter().zip(&self.inv_scale[split..]))
        {
            *xs = x * inv;
        }
        self.compute_tail_factors();
        self.tail_ready = true;
    }

    /// The tail factors from the scaled tail in `xs[split..]`.
    fn compute_tail_factors(&mut self) {
        let (d, split, k) = (self.d, self.split, self.neg_inv_two_sigma_sq);
        let centres = self.centres[..self.m * d].chunks_exact(d);
        for (f, c) in self.tail_factor.iter_mut().zip(centres) {
            *f = (squared_distance(&self.xs[split..], &c[split..]) * k).exp();
        }
    }

    fn update_shared_head(&mut self) {
        let (d, split) = (self.d, self.split);
        let first = &self.centres[..split];
        self.shared_head = self.centres[..self.m * d]
            .chunks_exact(d)
            .all(|c| c[..split] == *first);
    }

    /// Sets the per-component input scales (length `d`, each > 0).
    pub fn set_scale(&mut self, scale: &[f64]) {
        assert_eq!(scale.len(), self.d);
        for (inv, s) in self.inv_scale.iter_mut().zip(scale) {
            assert!(*s > 0.0, "input scales must be > 0");
            *inv = 1.0 / s;
        }
        self.tail_ready = false;
    }

    /// Sets the Gaussian width σ (scaled units, > 0); centres and Ŵ are kept (live tuning).
    pub fn set_sigma(&mut self, sigma: f64) {
        assert!(sigma > 0.0, "sigma must be > 0");
        self.sigma = sigma;
        self.neg_inv_two_sigma_sq = -1.0 / (2.0 * sigma * sigma);
        self.tail_ready = false;
    }

    /// Sets the bound on ‖Ŵ‖_F (N·m).
    pub fn set_weight_bound(&mut self, bound: f64) {
        self.weight_bound = bound;
    }

    /// Places `m` centres evenly on the diagonal of [−1, 1]^d (scaled units); one node sits at
    /// the origin. Ŵ restarts at zero.
    pub fn set_grid(&mut self, m: usize) {
        let m = m.clamp(1, self.max_nodes);
        let d = self.d;
        for j in 0..m {
            let c = if m == 1 {
                0.0
            } else {
                -1.0 + 2.0 * j as f64 / (m - 1) as f64
            };
            self.centres[j * d..(j + 1) * d].fill(c);
        }
        self.m = m;
        self.centres_changed();
    }

    /// Places the centres at the given points, in *unscaled* input units (each of length `d`);
    /// at most `max_nodes` are kept. Ŵ restarts at zero.
    pub fn set_centres<'a>(&mut self, points: impl IntoIterator<Item = &'a [f64]>) {
        let d = self.d;
        let mut m = 0;
        for p in points.into_iter().take(self.max_nodes) {
            assert_eq!(p.len(), d);
            let c = &mut self.centres[m * d..(m + 1) * d];
            for ((c, v), inv) in c.iter_mut().zip(p).zip(&self.inv_scale) {
                *c = v * inv;
            }
            m += 1;
        }
        self.m = m;
        self.centres_changed();
    }

    fn centres_changed(&mut self) {
        self.tail_ready = false;
        self.update_shared_head();
        self.reset_weights();
    }

    /// Ŵ = 0.
    pub fn reset_weights(&mut self) {
        self.weights.fill(0.0);
    }

    /// Number of active nodes m.
    pub fn nodes(&self) -> usize {
        self.m
    }

    /// Node capacity.
    pub fn max_nodes(&self) -> usize {
        self.max_nodes
    }

    /// Input dimension d.
    pub fn inputs(&self) -> usize {
        self.d
    }

    /// Gaussian width σ, scaled units.
    pub fn sigma(&self) -> f64 {
        self.sigma
    }

    /// The weights of output `i`, one per active node (N·m per unit activation).
    pub fn weights(&self, i: usize) -> &[f64] {
        &self.weights[i * self.max_nodes..][..self.m]
    }

    /// ‖Ŵ‖_F, N·m.
    pub fn weight_norm(&self) -> f64 {
        (0..self.n)
            .map(|i| dot(self.weights(i), self.weights(i)))
            .sum::<f64>()
            .sqrt()
    }

    /// The activations H of the last evaluation (length [`Self::nodes`]).
    pub fn activations(&self) -> &[f64] {
        &self.h[..self.m]
    }

    /// Computes H(x) for the input `x` (length `d`, unscaled). Allocation-free.
    #[inline]
    pub fn evaluate(&mut self, x: &[f64]) {
        debug_assert_eq!(x.len(), self.d);
        let (d, split, k) = (self.d, self.split, self.neg_inv_two_sigma_sq);
        for ((xs, x), inv) in self.xs[..split].iter_mut().zip(x).zip(&self.inv_scale) {
            *xs = x * inv;
        }
        if split == d {
            let centres = self.centres[..self.m * d].chunks_exact(d);
            for (h, c) in self.h.iter_mut().zip(centres) {
                *h = (squared_distance(&self.xs, c) * k).exp();
            }
            return;
        }
        if !(self.tail_ready && x[split..] == self.tail_x[..d - split]) {
            // This input's tail replaces the prepared one (a repeat of it is then prepared).
            self.prepare_tail(&x[split..]);
        }
        let m = self.m;
        if self.shared_head && m > 0 {
            let head = (squared_distance(&self.xs[..split], &self.centres[..split]) * k).exp();
            for (h, f) in self.h[..m].iter_mut().zip(&self.tail_factor) {
                *h = f * head;
            }
        } else {
            let centres = self.centres[..m * d].chunks_exact(d);
            for ((h, f), c) in self.h.iter_mut().zip(&self.tail_factor).zip(centres) {
                *h = f * (squared_distance(&self.xs[..split], &c[..split]) * k).exp();
            }
        }
    }

    /// Output i of Ŵᵀ H for the last evaluation.
    #[inline]
    pub fn output(&self, i: usize) -> f64 {
        dot(self.weights(i), &self.h[..self.m])
    }

    /// One cycle of the adaptive law with the last H: per output i, gain `gamma[i]` (F γ_i),
    /// error signal `r[i]`, leakage `leakage · ‖r‖`, over `dt` seconds, integrated exactly.
    /// Outputs with `hold_learning[i]` (anti-windup) keep only the decay. Then ‖Ŵ‖_F is bounded.
    #[inline]
    pub fn adapt(
        &mut self,
        gamma: &[f64],
        r: &[f64],
        leakage: f64,
        dt: f64,
        hold_learning: &[bool],
    ) {
        let r_norm = r[..self.n].iter().map(|v| v * v).sum::<f64>().sqrt();
        self.adapt_with(gamma, r, leakage * r_norm, dt, hold_learning);
    }

    /// Like [`Self::adapt`] with the decay rate per unit gain given directly (`k_norm` = K‖r‖,
    /// or the estimator's constant rate).
    #[inline]
    pub fn adapt_with(
        &mut self,
        gamma: &[f64],
        r: &[f64],
        k_norm: f64,
        dt: f64,
        hold_learning: &[bool],
    ) {
        let m = self.m;
        let mut norm_sq = 0.0;
        for i in 0..self.n {
            let a = k_norm * gamma[i];
            let (decay, gain) = if a * dt > 1e-12 {
                let decay = (-a * dt).exp();
                (decay, (1.0 - decay) / a)
            } else {
                (1.0, dt)
            };
            let b = if hold_learning[i] {
                0.0
            } else {
                gamma[i] * r[i] * gain
            };
            let w = &mut self.weights[i * self.max_nodes..][..m];
            for (w, h) in w.iter_mut().zip(&self.h[..m]) {
                *w = decay * *w + b * h;
            }
            norm_sq += dot(w, w);
        }
        let norm = norm_sq.sqrt();
        if norm > self.weight_bound {
            let s = self.weight_bound / norm;
            self.weights.iter_mut().for_each(|w| *w *= s);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn activation_is_one_at_a_centre_and_falls_with_the_scaled_distance() {
        let mut sut = RbfNetwork::new(2, 1, 4, 1.0, &[2.0, 1.0]);
        sut.set_centres([[2.0, 0.0].as_slice()]);
        sut.evaluate(&[2.0, 0.0]);
        assert!((sut.activations()[0] - 1.0).abs() < 1e-15);
        // one scaled unit away along either axis: exp(-1/2)
        sut.evaluate(&[4.0, 0.0]);
        assert!((sut.activations()[0] - (-0.5f64).exp()).abs() < 1e-12);
        sut.evaluate(&[2.0, 1.0]);
        assert!((sut.activations()[0] - (-0.5f64).exp()).abs() < 1e-12);
    }

    #[test]
    fn adaptation_drives_the_output_toward_the_target() {
        // Learn a constant 3.0: r = target − output, as in a stable error loop.
        let mut sut = RbfNetwork::new(1, 1, 4, 1.0, &[1.0]);
        sut.set_grid(3);
        sut.evaluate(&[0.1]);
        for _ in 0..20_000 {
            let r = 3.0 - sut.output(0);
            sut.adapt(&[10.0], &[r], 0.0, 1e-3, &[false]);
        }
        assert!((sut.output(0) - 3.0).abs() < 1e-6, "{}", sut.output(0));
    }

    #[test]
    fn large_leakage_is_a_stable_decay_not_a_divergence() {
        let mut sut = RbfNetwork::new(1, 1, 2, 1.0, &[1.0]);
        sut.set_grid(1);
        sut.evaluate(&[0.0]);
        sut.adapt(&[1.0], &[1.0], 0.0, 1.0, &[false]);
        let w0 = sut.output(0);
        assert!(w0 > 0.0);
        // a·T = 1e4 ≫ 2: forward Euler would flip sign and grow; the exact decay goes to b/a.
        for _ in 0..10 {
            sut.adapt_with(&[1.0], &[0.0], 1e4, 1.0, &[false]);
            assert!(sut.output(0) >= 0.0 && sut.output(0) <= w0);
        }
        assert!(sut.output(0) < 1e-12);
    }

    #[test]
    fn the_weight_norm_stays_within_its_bound() {
        let mut sut = RbfNetwork::new(1, 2, 4, 1.0, &[1.0]);
        sut.set_grid(4);
        sut.set_weight_bound(5.0);
        sut.evaluate(&[0.0]);
        for _ in 0..1000 {
            sut.adapt(&[100.0, 100.0], &[1.0, -1.0], 0.0, 1e-2, &[false, false]);
        }
        assert!(sut.weight_norm() <= 5.0 + 1e-9);
    }

    /// The control law's shape: 30 inputs split after 12, 23 centres with a zero head.
    fn split_net(shared_head: bool) -> RbfNetwork {
        let (n, d, m) = (6, 30, 23);
        let scale: Vec<f64> = (0..d).map(|k| 0.5 + 0.1 * k as f64).collect();
        let mut net = RbfNetwork::new(d, n, m, 1.5, &scale);
        let centres: Vec<Vec<f64>> = (0..m)
            .map(|j| {
                (0..d)
                    .map(|k| match k < 2 * n {
                        true if shared_head => 0.0,
                        true => 0.01 * (j * k) as f64,
                        false => ((j * 7 + k) as f64).sin(),
                    })
                    .collect()
            })
            .collect();
        net.set_centres(centres.iter().map(|c| c.as_slice()));
        for i in 0..n {
            for (j, w) in net.weights[i * m..][..m].iter_mut().enumerate() {
                *w = ((i + 2 * j) as f64).cos();
            }
        }
        net
    }

    fn input(k: usize) -> Vec<f64> {
        (0..30)
            .map(|c| ((k * 3 + c) as f64 * 0.37).cos() * 0.5)
            .collect()
    }

    #[test]
    fn a_split_network_gives_the_unsplit_activations_to_rounding() {
        for shared in [true, false] {
            let mut whole = split_net(shared);
            let mut split = split_net(shared);
            split.set_split(12);
            assert_eq!(split.shared_head, shared);
            for k in 0..50 {
                let x = input(k);
                whole.evaluate(&x);
                split.evaluate(&x);
                for (a, b) in whole.activations().iter().zip(split.activations()) {
                    assert!((a - b).abs() <= 1e-14 * a.abs().max(1e-300), "{a} {b}");
                }
            }
        }
    }

    #[test]
    fn a_prepared_tail_gives_the_unprepared_evaluation_bit_for_bit_and_a_wrong_one_is_ignored() {
        for shared in [true, false] {
            let mut cold = split_net(shared);
            let mut warm = split_net(shared);
            cold.set_split(12);
            warm.set_split(12);
            for k in 0..50 {
                let x = input(k);
                // Every third cycle the prepared tail is not the one that comes.
                let tail = if k % 3 == 2 { input(k + 1) } else { x.clone() };
                warm.prepare_tail(&tail[12..]);
                cold.evaluate(&x);
                warm.evaluate(&x);
                assert_eq!(cold.activations(), warm.activations(), "cycle {k}");
                for i in 0..6 {
                    assert_eq!(cold.output(i).to_bits(), warm.output(i).to_bits());
                }
            }
            // A new σ makes the prepared factors wrong: they are not used.
            warm.prepare_tail(&input(7)[12..]);
            warm.set_sigma(0.7);
            cold.set_sigma(0.7);
            warm.evaluate(&input(7));
            cold.evaluate(&input(7));
            assert_eq!(cold.activations(), warm.activations());
        }
    }

    #[test]
    fn a_held_output_only_decays() {
        let mut sut = RbfNetwork::new(1, 1, 2, 1.0, &[1.0]);
        sut.set_grid(1);
        sut.evaluate(&[0.0]);
        sut.adapt(&[1.0], &[1.0], 0.0, 1e-3, &[true]);
        assert_eq!(sut.output(0), 0.0);
    }
}
