//! What a source of disturbance information hands to the decision stage:
//! estimates `y_hat_{c,j}` of the disturbance derivatives `d_c^(j)` and bounds `eps_{c,j}`
//! on their errors, per disturbance channel `c` and derivative order `j`.
//!
//! ```text
//! nominal     y_hat = 0,          eps = 0
//! worst case  y_hat = 0,          eps = delta            (Assumption 1)
//! observer    y_hat = w_hat_sat,  eps = eps_sat          (12)-(13), Theorem 1
//! ```

/// The three sources of disturbance information: the paper's three
/// compared controllers are one controller with a different source.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SourceKind {
    /// Baseline of \[5\]: `y_hat = 0`, `eps = 0` (the disturbance is ignored).
    Nominal,
    /// Robust of \[14\], (31): `y_hat = 0`, `eps = delta` (Assumption-1 worst case).
    WorstCase,
    /// The DRCBF: `y_hat = w_hat_sat`, `eps = eps_sat` from the observers (12)-(13).
    Observer,
}

/// An index outside what [`Estimates`] holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error(
    "estimates hold channels 0..{channels} and orders 0..{orders}: channel {channel}, order {order} is out of range"
)]
pub struct EstimatesError {
    /// The channel asked for.
    pub channel: usize,
    /// The order asked for.
    pub order: usize,
    /// Channels held.
    pub channels: usize,
    /// Orders held.
    pub orders: usize,
}

/// Disturbance estimates `y_hat_{c,j}` and error bounds `eps_{c,j}` per channel `c` and
/// derivative order `j`: what a source of disturbance information (§2.9) provides.
///
/// ```
/// use drcbf_core::estimate::Estimates;
/// let mut est = Estimates::new(2, 2);
/// est.set(0, 1, 0.5, 0.1).unwrap();
/// assert!(est.set(2, 0, 0.5, 0.1).is_err()); // two channels: 0 and 1
/// assert_eq!(est.estimate(0, 1), 0.5);
/// assert_eq!(est.bound(0, 1), 0.1);
/// assert_eq!(est.estimate(1, 0), 0.0);
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct Estimates {
    channels: usize,
    orders: usize,
    estimate: Vec<f64>,
    bound: Vec<f64>,
}

impl Estimates {
    /// Zero estimates and zero bounds for `channels` disturbances and derivative orders
    /// `0..orders`.
    pub fn new(channels: usize, orders: usize) -> Self {
        Estimates {
            channels,
            orders,
            estimate: vec![0.0; channels * orders],
            bound: vec![0.0; channels * orders],
        }
    }
    /// Number of disturbance channels.
    pub fn channels(&self) -> usize {
        self.channels
    }
    /// Number of derivative orders held per channel.
    pub fn orders(&self) -> usize {
        self.orders
    }
    /// The estimate of `d_c^(j)` (0 outside the held range).
    #[inline]
    pub fn estimate(&self, c: usize, j: usize) -> f64 {
        self.index(c, j).map_or(0.0, |i| self.estimate[i])
    }
    /// The bound on `|d_c^(j) - y_hat_{c,j}|` (0 outside the held range).
    #[inline]
    pub fn bound(&self, c: usize, j: usize) -> f64 {
        self.index(c, j).map_or(0.0, |i| self.bound[i])
    }
    /// Sets estimate and bound of `d_c^(j)`.
    ///
    /// # Errors
    /// [`EstimatesError`] naming the channel or order outside the held range.
    pub fn set(
        &mut self,
        c: usize,
        j: usize,
        estimate: f64,
        bound: f64,
    ) -> Result<(), EstimatesError> {
        if c >= self.channels || j >= self.orders {
            return Err(EstimatesError {
                channel: c,
                order: j,
                channels: self.channels,
                orders: self.orders,
            });
        }
        self.put(c, j, estimate, bound);
        Ok(())
    }
    /// [`Self::set`] for indices in range by construction (the estimator's own loops).
    pub(crate) fn put(&mut self, c: usize, j: usize, estimate: f64, bound: f64) {
        if let Some(i) = self.index(c, j) {
            self.estimate[i] = estimate;
            self.bound[i] = bound;
        }
    }
    /// Sets every estimate and bound to zero (the nominal source).
    pub fn clear(&mut self) {
        self.estimate.iter_mut().for_each(|v| *v = 0.0);
        self.bound.iter_mut().for_each(|v| *v = 0.0);
    }
    fn index(&self, c: usize, j: usize) -> Option<usize> {
        (c < self.channels && j < self.orders).then_some(c * self.orders + j)
    }
}
