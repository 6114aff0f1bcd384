//! The derivative split (7) checked against finite differences of simulated trajectories:
//! the numerical route and the comparison shared by the tests of declared systems.
//!
//! For each declared system x' = f(x) + g(x) u + d(t) (the paper's (4)) the state is
//! integrated forward and backward in time from x0 with a constant input u and analytic
//! disturbances d_c(t) = a0 + a1 sin(omega t + phi), whose derivatives d_c^(j)(0) are known
//! in closed form. Every barrier is sampled along the trajectory and its derivatives
//! b^(i)(0), i = 1..r, are taken with high-order central finite differences. The library,
//! given the true y = {d_c^(j)(0)} as estimates with eps = 0, must reproduce
//!
//! ```text
//! b^(i)(0) = alpha_i(x0) + beta_i(x0, y)                     i < r
//! b^(r)(0) = alpha_r(x0) + beta_u(x0) u + beta_r(x0, y)                     (7)
//! ```
//!
//! and, independently of one another:
//! - beta_u from the difference of two trajectories whose constant inputs differ along
//!   one input direction (b^(r) is affine in u, b^(i<r) does not depend on u);
//! - alpha_i from a trajectory with d = 0 and u = 0 (alpha is the disturbance-free,
//!   input-free part);
//! - Gamma_i of (19) bounds the error made with perturbed estimates |y_hat - y| <= eps;
//! - the structure (relative degree r, disturbance relative degree r_D, the disturbance
//!   orders each barrier needs, the inputs present at order r, the degree of beta_i in y),
//!   worked out by hand for each barrier.
//!
//! The integrator (classical RK4 with compensated summation) and the finite-difference
//! weights (Fornberg's recursion) are written here; `tests/derivatives_fd.rs` checks them
//! on closed forms.

use drcbf::System;
use drcbf::derive::{Derivation, Split};
use drcbf::estimate::Estimates;

// ---------------------------------------------------------------------------------------
// Numerical route: analytic disturbances, RK4 integration, Fornberg stencils.
// ---------------------------------------------------------------------------------------

/// A smooth disturbance d(t) = a0 + a1 sin(omega t + phi).
#[derive(Clone, Copy, Debug)]
pub struct Wave {
    pub a0: f64,
    pub a1: f64,
    pub omega: f64,
    pub phi: f64,
}

impl Wave {
    pub const fn new(a0: f64, a1: f64, omega: f64, phi: f64) -> Self {
        Wave { a0, a1, omega, phi }
    }

    /// d(t).
    pub fn value(&self, t: f64) -> f64 {
        self.a0 + self.a1 * (self.omega * t + self.phi).sin()
    }

    /// d^(j)(0) in closed form: a1 omega^j sin(phi + j pi / 2) (+ a0 for j = 0).
    pub fn derivative_at_zero(&self, j: usize) -> f64 {
        let phase = self.phi + j as f64 * core::f64::consts::FRAC_PI_2;
        let oscillation = self.a1 * self.omega.powi(j as i32) * phase.sin();
        if j == 0 {
            self.a0 + oscillation
        } else {
            oscillation
        }
    }
}

/// Sampling grid: samples at t_k = k h0, k = -half..=half, each sample interval split
/// into `substeps` RK4 steps.
#[derive(Clone, Copy, Debug)]
pub struct Grid {
    pub h0: f64,
    pub half: usize,
    pub substeps: usize,
}

/// Central stencil of `2 points + 1` nodes with spacing `spacing * h0`.
#[derive(Clone, Copy, Debug)]
pub struct Stencil {
    pub points: usize,
    pub spacing: usize,
}

/// The sampling grid shared by all systems: samples every 5 ms on [-0.16 s, 0.16 s], RK4
/// steps of 0.125 ms (global error ~ 1e-16 relative on the O(1) time scales used, below
/// the rounding of the samples).
pub const GRID: Grid = Grid {
    h0: 0.005,
    half: 32,
    substeps: 40,
};

/// The main stencil: 17 nodes, spacing 20 ms (formal accuracy h^16 for b', h^14 for b'''').
pub const MAIN: Stencil = Stencil {
    points: 8,
    spacing: 4,
};

/// A second stencil (17 nodes, spacing 15 ms): its distance to MAIN measures the
/// finite-difference error actually achieved (truncation falls like h^14..h^16 and
/// rounding grows like 1/h^i, so comparing two spacings exposes either).
pub const CONTROL: Stencil = Stencil {
    points: 8,
    spacing: 3,
};

/// Fornberg's recursion: weights `c[m][j]` such that `sum_j c[m][j] f(nodes[j])`
/// approximates f^(m)(z), for m = 0..=max_order.
pub fn fornberg(z: f64, nodes: &[f64], max_order: usize) -> Vec<Vec<f64>> {
    let n = nodes.len();
    let mut c = vec![vec![0.0; n]; max_order + 1];
    let mut c1 = 1.0;
    let mut c4 = nodes[0] - z;
    c[0][0] = 1.0;
    for i in 1..n {
        let mn = i.min(max_order);
        let mut c2 = 1.0;
        let c5 = c4;
        c4 = nodes[i] - z;
        for j in 0..i {
            let c3 = nodes[i] - nodes[j];
            c2 *= c3;
            if j == i - 1 {
                for k in (1..=mn).rev() {
                    c[k][i] = c1 * (k as f64 * c[k - 1][i - 1] - c5 * c[k][i - 1]) / c2;
                }
                c[0][i] = -c1 * c5 * c[0][i - 1] / c2;
            }
            for k in (1..=mn).rev() {
                c[k][j] = (c4 * c[k][j] - k as f64 * c[k - 1][j]) / c3;
            }
            c[0][j] = c4 * c[0][j] / c3;
        }
        c1 = c2;
    }
    c
}

/// Derivatives 0..=max_order at t = 0 of samples taken on `grid` (index `grid.half` is
/// t = 0), from the central `stencil`.
pub fn central_derivatives(
    samples: &[f64],
    grid: &Grid,
    stencil: &Stencil,
    max_order: usize,
) -> Vec<f64> {
    let p = stencil.points as isize;
    let nodes: Vec<f64> = (-p..=p).map(|k| k as f64).collect();
    let weights = fornberg(0.0, &nodes, max_order);
    let h = grid.h0 * stencil.spacing as f64;
    assert!(
        stencil.points * stencil.spacing <= grid.half,
        "stencil wider than the grid"
    );
    (0..=max_order)
        .map(|m| {
            let sum: f64 = (-p..=p)
                .zip(&weights[m])
                .map(|(k, w)| {
                    let index = grid.half as isize + k * stencil.spacing as isize;
                    w * samples[index as usize]
                })
                .sum();
            sum / h.powi(m as i32)
        })
        .collect()
}

/// A right-hand side x' = F(t, x).
pub trait Field {
    fn dim(&self) -> usize;
    fn rate(&self, t: f64, x: &[f64], out: &mut [f64]);
}

/// Classical RK4 from (t0, x0) over `steps` steps of `dt` (negative: backward), with
/// compensated (Kahan) summation of the state updates; calls `visit(step, x)` after each
/// step.
pub fn integrate(
    field: &impl Field,
    t0: f64,
    x0: &[f64],
    dt: f64,
    steps: usize,
    mut visit: impl FnMut(usize, &[f64]),
) {
    let n = field.dim();
    let mut x = x0.to_vec();
    let mut compensation = vec![0.0; n];
    let mut stage = vec![0.0; n];
    let mut k = vec![vec![0.0; n]; 4];
    for step in 1..=steps {
        let t = t0 + (step - 1) as f64 * dt;
        field.rate(t, &x, &mut k[0]);
        for s in 0..n {
            stage[s] = x[s] + 0.5 * dt * k[0][s];
        }
        field.rate(t + 0.5 * dt, &stage, &mut k[1]);
        for s in 0..n {
            stage[s] = x[s] + 0.5 * dt * k[1][s];
        }
        field.rate(t + 0.5 * dt, &stage, &mut k[2]);
        for s in 0..n {
            stage[s] = x[s] + dt * k[2][s];
        }
        field.rate(t + dt, &stage, &mut k[3]);
        for s in 0..n {
            let increment = dt / 6.0 * (k[0][s] + 2.0 * k[1][s] + 2.0 * k[2][s] + k[3][s]);
            let y = increment - compensation[s];
            let sum = x[s] + y;
            compensation[s] = (sum - x[s]) - y;
            x[s] = sum;
        }
        visit(step, &x);
    }
}

/// The declared system driven by a constant input and analytic disturbances
/// (`waves = None`: d = 0).
pub struct Driven<'a, Sys> {
    pub sys: &'a Sys,
    pub u: &'a [f64],
    pub waves: Option<&'a [Wave]>,
}

impl<Sys: System> Field for Driven<'_, Sys> {
    fn dim(&self) -> usize {
        self.sys.model().state_dim()
    }

    fn rate(&self, t: f64, x: &[f64], out: &mut [f64]) {
        let mut scratch = vec![0.0; self.sys.model().input_entries.len()];
        self.sys.nominal_rate(x, self.u, out, &mut scratch);
        if let Some(waves) = self.waves {
            for (d, wave) in self.sys.model().disturbances.iter().zip(waves) {
                out[d.state] += wave.value(t);
            }
        }
    }
}

/// Samples of every barrier along the trajectory through x0 at t = 0, on `grid`:
/// `result[k][grid.half + i]` is b_k(x(i h0)).
pub fn barrier_samples<Sys: System>(
    field: &Driven<'_, Sys>,
    x0: &[f64],
    grid: &Grid,
) -> Vec<Vec<f64>> {
    let p = field.sys.model().barriers.len();
    let len = 2 * grid.half + 1;
    let mut samples = vec![vec![f64::NAN; len]; p];
    let record = |samples: &mut Vec<Vec<f64>>, index: usize, x: &[f64]| {
        for (k, row) in samples.iter_mut().enumerate() {
            row[index] = field.sys.barrier(k, x);
        }
    };
    record(&mut samples, grid.half, x0);
    let dt = grid.h0 / grid.substeps as f64;
    let steps = grid.half * grid.substeps;
    for direction in [1.0, -1.0] {
        integrate(field, 0.0, x0, direction * dt, steps, |step, x| {
            if step % grid.substeps == 0 {
                let offset = step / grid.substeps;
                let index = if direction > 0.0 {
                    grid.half + offset
                } else {
                    grid.half - offset
                };
                record(&mut samples, index, x);
            }
        });
    }
    samples
}

/// Finite-difference derivatives 0..=order of one barrier, from MAIN, and the measured
/// finite-difference error |MAIN - CONTROL| per order.
pub struct FdDerivatives {
    pub value: Vec<f64>,
    pub error: Vec<f64>,
}

pub fn fd_derivatives(samples: &[f64], grid: &Grid, order: usize) -> FdDerivatives {
    let value = central_derivatives(samples, grid, &MAIN, order);
    let control = central_derivatives(samples, grid, &CONTROL, order);
    let error = value
        .iter()
        .zip(&control)
        .map(|(a, b)| (a - b).abs())
        .collect();
    FdDerivatives { value, error }
}

// ---------------------------------------------------------------------------------------
// The comparison.
// ---------------------------------------------------------------------------------------

/// The finite-difference route must itself be this accurate, relative to the largest
/// term at each order (|b^(i)| along any of the trajectories, |alpha_i|, |beta_i|,
/// |beta_u u|, |beta_u| times the input step). Measured by |MAIN - CONTROL|: at most
/// 2.2e-9 over all systems and orders (b'''' of the flexible joint's link angle; 5e-11 or
/// less at orders 1 to 3, 1e-13 or less at order 1). Halving or doubling the sample
/// spacing makes it worse (rounding, respectively truncation, takes over), so this is
/// close to the best a double-precision stencil does here; the limit leaves a factor 10.
pub const FD_ERROR_LIMIT: f64 = 2e-8;

/// Agreement required between the library and the finite differences, on the same
/// scale. The library's Taylor arithmetic is exact to rounding, so the difference is the
/// finite-difference error, bounded by FD_ERROR_LIMIT; 5 times that limit (measured
/// agreement: 5e-10 or better) still detects any wrong term, which changes b^(i) by
/// 1e-3 or more of its scale at the chosen states.
pub const REL_TOL: f64 = 5.0 * FD_ERROR_LIMIT;

/// Step of each input between the two trajectories whose difference gives beta_u.
pub const INPUT_STEP: f64 = 0.7;

/// Relative half-width eps of the perturbed estimates of the Gamma check:
/// eps_{c,j} = EPS_FRACTION (|d_c^(j)(0)| + 0.1).
pub const EPS_FRACTION: f64 = 0.05;

/// A barrier's structure worked out by hand.
pub struct Expected {
    pub name: &'static str,
    pub relative_degree: usize,
    pub disturbance_relative_degree: Option<usize>,
    pub disturbance_orders: &'static [usize],
    pub inputs: &'static [usize],
    pub beta_degrees: &'static [usize],
}

/// One system at one operating point.
pub struct Case<'a, Sys> {
    pub sys: Sys,
    pub x0: &'a [f64],
    pub u: &'a [f64],
    pub waves: &'a [Wave],
    pub expected: &'a [Expected],
}

/// Largest relative errors at one derivative order of one barrier.
#[derive(Clone, Copy, Debug, Default)]
pub struct Agreement {
    /// alpha_i + beta_i(y) (+ beta_u u) against b^(i) along the disturbed trajectory.
    pub full: f64,
    /// alpha_i against b^(i) along the trajectory with d = 0, u = 0.
    pub alpha: f64,
    /// beta_u (or 0 below r) against the difference of two trajectories' b^(i).
    pub input: f64,
    /// Measured error of the finite-difference route itself.
    pub fd: f64,
    /// Largest error of the perturbed estimate over its Gamma bound.
    pub gamma_ratio: f64,
}

pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

pub fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * a.abs().max(b.abs()).max(f64::MIN_POSITIVE)
}

/// Runs every check on `case` and returns the agreement per barrier and order
/// (`result[k][i - 1]` for order i).
pub fn check<Sys: System>(case: &Case<'_, Sys>) -> Vec<Vec<Agreement>> {
    let sys = &case.sys;
    let model = *sys.model();
    let m = model.input_dim();
    let channels = model.disturbances.len();
    assert_eq!(case.x0.len(), model.state_dim());
    assert_eq!(case.u.len(), m);
    assert_eq!(case.waves.len(), channels);
    assert_eq!(case.expected.len(), model.barriers.len());

    // Structure, by hand.
    let mut derivation = Derivation::new(sys).expect("derivation");
    for (k, want) in case.expected.iter().enumerate() {
        let st = derivation.structure(k);
        println!("{}: {st}", model.name);
        assert_eq!(st.name, want.name);
        assert_eq!(st.index, k);
        assert_eq!(st.relative_degree, want.relative_degree, "{}: r", want.name);
        assert_eq!(
            st.disturbance_relative_degree, want.disturbance_relative_degree,
            "{}: r_D",
            want.name
        );
        assert_eq!(
            st.disturbance_orders, want.disturbance_orders,
            "{}: disturbance orders",
            want.name
        );
        assert_eq!(st.inputs, want.inputs, "{}: inputs at order r", want.name);
        let degrees: Vec<Option<usize>> = want.beta_degrees.iter().map(|&d| Some(d)).collect();
        assert_eq!(st.beta_degrees, degrees, "{}: degrees of beta_i", want.name);
    }
    let orders = derivation.max_relative_degree();
    let grid = GRID;

    // The library at x0 with the true disturbance derivatives and eps = 0.
    let mut truth = Estimates::new(channels, orders);
    let mut perturbed = Estimates::new(channels, orders);
    for (c, wave) in case.waves.iter().enumerate() {
        for j in 0..orders {
            let y = wave.derivative_at_zero(j);
            let eps = EPS_FRACTION * (y.abs() + 0.1);
            let sign = if (c + j) % 2 == 0 { 1.0 } else { -1.0 };
            truth.set(c, j, y, 0.0).unwrap();
            perturbed.set(c, j, y + sign * eps, eps).unwrap();
        }
    }
    let exact: Vec<Split> = derivation
        .evaluate_all(sys, case.x0, &truth)
        .expect("evaluation at the true disturbance derivatives")
        .to_vec();
    let rough: Vec<Split> = derivation
        .evaluate_all(sys, case.x0, &perturbed)
        .expect("evaluation at perturbed estimates")
        .to_vec();

    // Trajectories: the disturbed one with u, one per input direction with u + step e_j,
    // and the free one (d = 0, u = 0).
    let disturbed = barrier_samples(
        &Driven {
            sys,
            u: case.u,
            waves: Some(case.waves),
        },
        case.x0,
        &grid,
    );
    let stepped: Vec<Vec<Vec<f64>>> = (0..m)
        .map(|j| {
            let mut u = case.u.to_vec();
            u[j] += INPUT_STEP;
            barrier_samples(
                &Driven {
                    sys,
                    u: &u,
                    waves: Some(case.waves),
                },
                case.x0,
                &grid,
            )
        })
        .collect();
    let zero_input = vec![0.0; m];
    let free = barrier_samples(
        &Driven {
            sys,
            u: &zero_input,
            waves: None,
        },
        case.x0,
        &grid,
    );

    let mut result = Vec::new();
    for (k, want) in case.expected.iter().enumerate() {
        let name = want.name;
        let r = want.relative_degree;
        let split = &exact[k];
        assert_eq!(split.relative_degree(), r, "{name}: split length");
        assert_eq!(split.beta_u.len(), m, "{name}: beta_u length");
        let b0 = sys.barrier(k, case.x0);
        assert!(close(split.b, b0, 1e-15), "{name}: b {} vs {b0}", split.b);
        assert!(close(split.alpha[0], b0, 1e-15), "{name}: alpha_0");
        assert_eq!(split.beta[0], 0.0, "{name}: beta_0");

        let fd_disturbed = fd_derivatives(&disturbed[k], &grid, r);
        let fd_free = fd_derivatives(&free[k], &grid, r);
        let fd_stepped: Vec<FdDerivatives> = stepped
            .iter()
            .map(|s| fd_derivatives(&s[k], &grid, r))
            .collect();
        let input_term = dot(&split.beta_u, case.u);

        let mut per_order = Vec::new();
        for i in 1..=r {
            let at_r = i == r;
            let term_u = if at_r { input_term } else { 0.0 };
            let mut scale = fd_disturbed.value[i]
                .abs()
                .max(fd_free.value[i].abs())
                .max(split.alpha[i].abs())
                .max(split.beta[i].abs())
                .max(term_u.abs());
            for fd in &fd_stepped {
                scale = scale.max(fd.value[i].abs());
            }
            for &g in &split.beta_u {
                scale = scale.max((g * INPUT_STEP).abs());
            }
            assert!(scale > 0.0, "{name}, order {i}: every term vanishes");
            let mut fd_error = fd_disturbed.error[i].max(fd_free.error[i]);
            for fd in &fd_stepped {
                fd_error = fd_error.max(fd.error[i]);
            }
            let mut agreement = Agreement {
                fd: fd_error / scale,
                ..Agreement::default()
            };
            assert!(
                agreement.fd < FD_ERROR_LIMIT,
                "{name}, order {i}: finite-difference route error {:e} too large",
                agreement.fd
            );

            // b^(i) along the disturbed trajectory.
            let library = split.derivative(i) + term_u;
            agreement.full = (library - fd_disturbed.value[i]).abs() / scale;
            assert!(
                agreement.full < REL_TOL,
                "{name}, order {i}: {} = {library} vs finite differences {} (rel {:e})",
                if at_r {
                    "alpha + beta(y) + beta_u u"
                } else {
                    "alpha + beta(y)"
                },
                fd_disturbed.value[i],
                agreement.full
            );

            // alpha_i along the free trajectory.
            agreement.alpha = (split.alpha[i] - fd_free.value[i]).abs() / scale;
            assert!(
                agreement.alpha < REL_TOL,
                "{name}, order {i}: alpha {} vs finite differences with d = 0, u = 0: {} (rel {:e})",
                split.alpha[i],
                fd_free.value[i],
                agreement.alpha
            );

            // beta_u by differencing two inputs; no input dependence below r.
            for (j, fd) in fd_stepped.iter().enumerate() {
                let measured = (fd.value[i] - fd_disturbed.value[i]) / INPUT_STEP;
                let predicted = if at_r { split.beta_u[j] } else { 0.0 };
                let err = (measured - predicted).abs() * INPUT_STEP / scale;
                assert!(
                    err < REL_TOL,
                    "{name}, order {i}, input `{}`: beta_u {predicted} vs difference {measured} (rel {err:e})",
                    model.inputs[j]
                );
                agreement.input = agreement.input.max(err);
            }

            // Gamma with eps = 0 vanishes; with eps > 0 it bounds the estimate's error.
            assert!(
                split.gamma[i].abs() <= 1e-14 * scale,
                "{name}, order {i}: Gamma {} with eps = 0",
                split.gamma[i]
            );
            let coarse = &rough[k];
            assert!(
                close(coarse.alpha[i], split.alpha[i], 1e-11),
                "{name}, order {i}: alpha depends on the estimates ({} vs {})",
                coarse.alpha[i],
                split.alpha[i]
            );
            let miss = (coarse.derivative(i) + dot(&coarse.beta_u, case.u) * f64::from(at_r)
                - fd_disturbed.value[i])
                .abs();
            assert!(
                miss <= coarse.gamma[i] + REL_TOL * scale,
                "{name}, order {i}: |b^(i) - estimate| = {miss:e} exceeds Gamma = {:e}",
                coarse.gamma[i]
            );
            agreement.gamma_ratio = if coarse.gamma[i] > 0.0 {
                miss / coarse.gamma[i]
            } else {
                0.0
            };
            per_order.push(agreement);
        }
        for (j, (a, b)) in rough[k].beta_u.iter().zip(&split.beta_u).enumerate() {
            assert!(
                close(*a, *b, 1e-12),
                "{name}: beta_u[{j}] depends on the estimates"
            );
        }
        result.push(per_order);
    }
    for (want, per_order) in case.expected.iter().zip(&result) {
        for (i, a) in per_order.iter().enumerate() {
            println!(
                "{}::{} order {}: full {:.1e}, alpha {:.1e}, beta_u {:.1e}, fd route {:.1e}, miss/Gamma {:.2}",
                model.name,
                want.name,
                i + 1,
                a.full,
                a.alpha,
                a.input,
                a.fd,
                a.gamma_ratio
            );
        }
    }
    result
}
