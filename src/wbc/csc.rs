//! The one place where the crate's problem data become clarabel's CSC arrays.
//!
//! A matrix is described by a function that emits `(row, col, value)` entries in a
//! fixed order that does not depend on the values. At setup the entries are recorded
//! and sorted into a CSC pattern; each tick the same function is run again and its
//! values are scattered into a preallocated `nzval` array in CSC order, which is then
//! handed to clarabel's `update_A` / `update_P`. Structural zeros are kept, so the
//! sparsity pattern never changes.

use clarabel::algebra::CscMatrix;

/// Receives the entries of a matrix, in emission order.
pub(crate) enum Emitter<'a> {
    /// Recording the pattern (setup).
    Record(Vec<(usize, usize, f64)>),
    /// Writing values into CSC order (each tick).
    Write {
        /// Emission index to CSC position.
        perm: &'a [usize],
        /// The CSC values.
        nzval: &'a mut [f64],
        /// Next emission index.
        next: usize,
    },
}

impl Emitter<'_> {
    /// Emits one entry. In `Write` mode an entry beyond the recorded pattern is
    /// ignored (and detected by [`Emitter::count`]).
    #[inline]
    pub(crate) fn push(&mut self, row: usize, col: usize, value: f64) {
        match self {
            Emitter::Record(v) => v.push((row, col, value)),
            Emitter::Write { perm, nzval, next } => {
                if let Some(&p) = perm.get(*next) {
                    nzval[p] = value;
                }
                *next += 1;
            }
        }
    }

    /// Number of entries emitted so far.
    pub(crate) fn count(&self) -> usize {
        match self {
            Emitter::Record(v) => v.len(),
            Emitter::Write { next, .. } => *next,
        }
    }
}

/// A fixed CSC pattern and the permutation from emission order to CSC order.
#[derive(Debug, Clone)]
pub(crate) struct CscLayout {
    perm: Vec<usize>,
    /// CSC values in the pattern's order, rewritten each tick.
    pub(crate) nzval: Vec<f64>,
}

impl CscLayout {
    /// Builds the CSC matrix (m × n) of the recorded entries and the layout that
    /// rewrites its values. Duplicate `(row, col)` entries are not allowed (the
    /// emitting code never produces them; they would be summed by a triplet build).
    pub(crate) fn build(
        m: usize,
        n: usize,
        entries: &[(usize, usize, f64)],
    ) -> (CscMatrix<f64>, Self) {
        let mut order: Vec<usize> = (0..entries.len()).collect();
        order.sort_by_key(|&k| (entries[k].1, entries[k].0));
        let mut colptr = vec![0usize; n + 1];
        let mut rowval = Vec::with_capacity(entries.len());
        let mut nzval = Vec::with_capacity(entries.len());
        let mut perm = vec![0usize; entries.len()];
        for (pos, &k) in order.iter().enumerate() {
            let (r, c, v) = entries[k];
            colptr[c + 1] += 1;
            rowval.push(r);
            nzval.push(v);
            perm[k] = pos;
        }
        for c in 0..n {
            colptr[c + 1] += colptr[c];
        }
        let matrix = CscMatrix::new(m, n, colptr, rowval, nzval.clone());
        (matrix, Self { perm, nzval })
    }

    /// An emitter that writes into this layout's values.
    pub(crate) fn writer(&mut self) -> Emitter<'_> {
        Emitter::Write {
            perm: &self.perm,
            nzval: &mut self.nzval,
            next: 0,
        }
    }

    /// Number of structural entries.
    pub(crate) fn len(&self) -> usize {
        self.perm.len()
    }
}
