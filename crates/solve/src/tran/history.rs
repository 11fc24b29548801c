//! The accepted points the integrator remembers: a ring of the last three
//! (t, x), preallocated, so that accepting a step copies into the oldest
//! buffer instead of allocating.

/// The last (up to three) accepted points, oldest first.
pub(super) struct History {
    t: [f64; 3],
    x: [Vec<f64>; 3],
    len: usize,
}

impl History {
    /// A history holding the single point (t0, x0).
    pub(super) fn new(t0: f64, x0: &[f64]) -> History {
        let n = x0.len();
        History {
            t: [t0, 0.0, 0.0],
            x: [x0.to_vec(), vec![0.0; n], vec![0.0; n]],
            len: 1,
        }
    }

    /// How many points are held (1 to 3).
    pub(super) fn len(&self) -> usize {
        self.len
    }

    /// The i-th point, oldest first.
    pub(super) fn get(&self, i: usize) -> (f64, &[f64]) {
        debug_assert!(i < self.len);
        (self.t[i], &self.x[i])
    }

    /// The k-th point counted back from the newest (`back(0)` is the last
    /// accepted point).
    pub(super) fn back(&self, k: usize) -> (f64, &[f64]) {
        self.get(self.len - 1 - k)
    }

    /// The last step, tₙ − tₙ₋₁ (0 with a single point).
    pub(super) fn h1(&self) -> f64 {
        if self.len >= 2 {
            self.t[self.len - 1] - self.t[self.len - 2]
        } else {
            0.0
        }
    }

    /// The step before the last, tₙ₋₁ − tₙ₋₂, when three points are held.
    pub(super) fn h2(&self) -> Option<f64> {
        (self.len >= 3).then(|| self.t[self.len - 2] - self.t[self.len - 3])
    }

    /// Appends an accepted point, forgetting the oldest when three are held.
    pub(super) fn push(&mut self, t: f64, x: &[f64]) {
        if self.len == 3 {
            self.drop_oldest();
        }
        self.t[self.len] = t;
        self.x[self.len].copy_from_slice(x);
        self.len += 1;
    }

    /// Forgets the oldest point (its buffer is reused by the next push).
    pub(super) fn drop_oldest(&mut self) {
        self.t[..self.len].rotate_left(1);
        self.x[..self.len].rotate_left(1);
        self.len -= 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keeps_the_last_three_in_order() {
        let mut h = History::new(0.0, &[0.0]);
        assert_eq!((h.len(), h.h1(), h.h2()), (1, 0.0, None));
        for k in 1..=4 {
            h.push(k as f64 * 0.5, &[k as f64]);
        }
        assert_eq!(h.len(), 3);
        assert_eq!(h.get(0), (1.0, &[2.0][..]));
        assert_eq!(h.back(0), (2.0, &[4.0][..]));
        assert_eq!((h.h1(), h.h2()), (0.5, Some(0.5)));
        h.drop_oldest();
        assert_eq!((h.len(), h.get(0).0, h.back(0).0), (2, 1.5, 2.0));
        h.push(3.0, &[6.0]);
        assert_eq!((h.get(0).0, h.get(1).0, h.get(2).0), (1.5, 2.0, 3.0));
    }
}
