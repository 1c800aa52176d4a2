//! The fixture path shared by the cycle bench and the `actuator_fit` example.

use arm_interfaces::Trajectory;

/// An 11-segment rest-to-rest quintic trajectory through pseudo-random nodes, 1 s per segment.
pub fn fixture_trajectory(n: usize) -> Trajectory {
    let mut t = Trajectory::empty(n);
    t.id = 1;
    t.n_segments = 11;
    let node = |k: usize, j: usize| 0.4 * ((k * 7 + j * 3) as f64).sin();
    for k in 0..11 {
        t.durations[k] = 1.0;
        for j in 0..n {
            let (p0, p1) = (node(k, j), node(k + 1, j));
            let h = p1 - p0;
            t.coeffs[k][j] = [p0, 0.0, 0.0, 10.0 * h, -15.0 * h, 6.0 * h];
        }
    }
    t
}
