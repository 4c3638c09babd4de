//! The discretised conicity model tabulated for one step size.
//!
//! With the input held over the step, the model is linear in the augmented
//! state `z = [x; u]` (`u̇ = 0`):
//!
//! ```text
//! ż = Â(λ) z,   Â(λ) = Â₀ + λ₁ Ê₁ + λ₂ Ê₂,
//! ```
//!
//! where `Ê_p` holds what a unit λ_p adds: the creep-moment entries
//! `−g` at (dψw_p, yw_p), `+g` at the record-error state and at the input
//! u_p (DESIGN.md §3). On a linear system both discretisations are a
//! matrix polynomial of `hÂ`: explicit Euler `I + hÂ`, classical RK4 the
//! Taylor polynomial `I + hÂ + (hÂ)²/2 + (hÂ)³/6 + (hÂ)⁴/24` (Horner:
//! `I + hÂ(I + h/2 Â(I + h/3 Â(I + h/4 Â)))`). So the discrete map is
//! `z' = T(λ) z` with `T` a matrix polynomial in (λ₁, λ₂) whose
//! coefficients depend on h only, and its derivatives are
//! `∂x'/∂x = T_xx(λ)`, `∂x'/∂λ_p = ∂T_x/∂λ_p(λ) z` — the same values the
//! generic RK4 wrapper's stage recursions give, to rounding.
//!
//! [`StepTable::new`] computes the coefficients once for the sample
//! period by running that Horner scheme on polynomials in λ. For the rail
//! model most products with two `Ê` vanish: `Ê_i Â₀ᵇ Ê_j` is non-zero only
//! if b steps of Â₀ lead from the yaw rate ψ̇w_j (the row of `Ê_j`) to a
//! column of `Ê_i` (y_w,i, the record error, the input). The yaw rate
//! enters the lateral acceleration of its own wheelset, which reaches y_w
//! through ẏw: b = 2, and only for i = j. So the only quadratic terms are
//! `(h⁴/24) Ê_i Â₀² Ê_i`, one entry per column of `Ê_i` (2, 4 or 6 in all
//! with the alignment ignored, as input, recorded with error), and there
//! are none of degree three or four. The construction does not assume
//! this: it computes every coefficient and checks. The table keeps `T` at λ = 0, the two linear
//! coefficients dense, and the quadratic terms as a list of entries; it
//! is used only when the higher coefficients are exactly zero and the
//! list is short (otherwise the caller evaluates the stages).

use faer::MatMut;

/// The most columns with quadratic terms a table keeps (the rail model
/// has 4: the two y_w and u columns, λ_p² each; 6 with the record-error
/// states).
const MAX_QUADRATIC: usize = 8;

/// The quadratic terms of one column of `T`: `λ_i λ_j q` in column `col`
/// of z (i ≤ j). Kept as a whole column so that they are added with
/// vector operations (scalar additions into columns just stored, then
/// reloaded as vectors, stall on store forwarding).
#[derive(Debug, Clone, Copy)]
pub(crate) struct QuadraticColumn<const N: usize> {
    pub col: usize,
    pub i: usize,
    pub j: usize,
    pub q: [f64; N],
}

/// The discrete map `z' = T(λ) z` of a step of size `h` (module docs),
/// column-major, split into the columns acting on x and on u.
///
/// The matrices come first and the table starts on a 64-byte boundary
/// (`repr(C, align(64))`), so that at n = 16 every column the step loads
/// as a vector starts on a cache line (as the filters' matrices,
/// `kalman`'s fixed-size path).
#[derive(Debug, Clone)]
#[repr(C, align(64))]
pub(crate) struct StepTable<const N: usize> {
    /// `T` at λ = 0, columns acting on x.
    pub f0: [[f64; N]; N],
    /// `∂T/∂λ_p` at λ = 0, columns acting on x.
    pub d: [[[f64; N]; N]; 2],
    /// `T` at λ = 0, columns acting on u.
    pub f0_u: [[f64; N]; 2],
    /// `∂T/∂λ_p` at λ = 0, columns acting on u.
    pub d_u: [[[f64; N]; 2]; 2],
    /// The step the table is for (s).
    pub h: f64,
    /// The quadratic terms (the first `monomial_end[2]` are used),
    /// grouped by monomial: λ₁² before `monomial_end[0]`, then λ₁λ₂
    /// before `monomial_end[1]`, then λ₂².
    pub quadratic: [QuadraticColumn<N>; MAX_QUADRATIC],
    pub monomial_end: [usize; 3],
    /// Indices into `quadratic` of the terms on x columns (the first
    /// `x_quadratic_count`), in column order.
    pub x_quadratic: [usize; MAX_QUADRATIC],
    pub x_quadratic_count: usize,
    /// Whether the CPU has fused multiply–add ([`fma_available`]): the
    /// sums are then formed with `mul_add`, one instruction and one
    /// rounding per term instead of two, in the vector code of the
    /// filter step the evaluation is inlined into.
    pub fused: bool,
}

/// Whether this CPU executes `f64::mul_add` as one instruction. Without it
/// `mul_add` is a call to a software `fma` routine, many times slower than a
/// multiply and an add, so the table then uses those.
fn fma_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("fma")
    }
    #[cfg(target_arch = "aarch64")]
    {
        true
    }
    #[cfg(not(any(target_arch = "x86_64", target_arch = "aarch64")))]
    {
        false
    }
}

/// `a · b + c`: fused (one rounding) when `FUSED`, else a multiply and an
/// add.
#[inline(always)]
fn madd<const FUSED: bool>(a: f64, b: f64, c: f64) -> f64 {
    if FUSED { a.mul_add(b, c) } else { a * b + c }
}

/// The monomials λ₁ᵃ λ₂ᵇ of degree ≤ 4, by degree.
const MONOMIALS: [(usize, usize); 15] = [
    (0, 0),
    (1, 0),
    (0, 1),
    (2, 0),
    (1, 1),
    (0, 2),
    (3, 0),
    (2, 1),
    (1, 2),
    (0, 3),
    (4, 0),
    (3, 1),
    (2, 2),
    (1, 3),
    (0, 4),
];

fn monomial(a: usize, b: usize) -> Option<usize> {
    MONOMIALS.iter().position(|&m| m == (a, b))
}

impl<const N: usize> StepTable<N> {
    /// The table of `T(hÂ(λ))` for the Horner factors `horner` (Euler
    /// `[h]`, RK4 `[h/4, h/3, h/2, h]`: `M ← I + c Â M` for each, from
    /// M = I), with `Â₀ = [[a0, 0], [0, 0]]` and `Ê_p` given by `entries`
    /// `(row, column of z, p, value per unit λ_p)`. `None` when `T` has
    /// terms of degree three or more in λ, or more quadratic entries than
    /// the table keeps.
    pub fn new(
        a0: &[[f64; N]; N],
        entries: &[(usize, usize, usize, f64)],
        horner: &[f64],
        h: f64,
    ) -> Option<Self> {
        let nz = N + 2;
        let at = |i: usize, j: usize| j * nz + i;
        // One dense nz × nz matrix per monomial; M = I.
        let mut m = vec![vec![0.0; nz * nz]; MONOMIALS.len()];
        for i in 0..nz {
            m[0][at(i, i)] = 1.0;
        }
        for &c in horner {
            let mut next = vec![vec![0.0; nz * nz]; MONOMIALS.len()];
            for (t, &(a, b)) in MONOMIALS.iter().enumerate() {
                // Â₀ M_(a,b): only the x rows of Â₀ are non-zero.
                for j in 0..nz {
                    for k in 0..N {
                        let s = m[t][at(k, j)];
                        if s != 0.0 {
                            for i in 0..N {
                                next[t][at(i, j)] += a0[k][i] * s;
                            }
                        }
                    }
                }
                // Ê_p M_(monomial / λ_p).
                for &(r, col, p, v) in entries {
                    let src = match p {
                        0 => a.checked_sub(1).and_then(|a1| monomial(a1, b)),
                        _ => b.checked_sub(1).and_then(|b1| monomial(a, b1)),
                    };
                    if let Some(src) = src {
                        for j in 0..nz {
                            next[t][at(r, j)] += v * m[src][at(col, j)];
                        }
                    }
                }
                for e in next[t].iter_mut() {
                    *e *= c;
                }
            }
            for i in 0..nz {
                next[0][at(i, i)] += 1.0;
            }
            m = next;
        }
        // Only the x rows of T matter (the u rows are the identity).
        let x_rows_zero = |t: usize| (0..nz).all(|j| (0..N).all(|i| m[t][at(i, j)] == 0.0));
        if !(6..MONOMIALS.len()).all(x_rows_zero) {
            return None;
        }
        let mut quadratic = [QuadraticColumn {
            col: 0,
            i: 0,
            j: 0,
            q: [0.0; N],
        }; MAX_QUADRATIC];
        let mut quadratic_count = 0;
        let mut monomial_end = [0; 3];
        for (g, (t, (i, j))) in [(3, (0, 0)), (4, (0, 1)), (5, (1, 1))]
            .into_iter()
            .enumerate()
        {
            for col in 0..nz {
                let q: [f64; N] = std::array::from_fn(|row| m[t][at(row, col)]);
                if q.iter().any(|&v| v != 0.0) {
                    if quadratic_count == MAX_QUADRATIC {
                        return None;
                    }
                    quadratic[quadratic_count] = QuadraticColumn { col, i, j, q };
                    quadratic_count += 1;
                }
            }
            monomial_end[g] = quadratic_count;
        }
        let mut x_quadratic = [0; MAX_QUADRATIC];
        let mut x_quadratic_count = 0;
        for col in 0..N {
            for (k, qc) in quadratic[..quadratic_count].iter().enumerate() {
                if qc.col == col {
                    x_quadratic[x_quadratic_count] = k;
                    x_quadratic_count += 1;
                }
            }
        }
        let x_cols = |t: usize| -> [[f64; N]; N] {
            std::array::from_fn(|j| std::array::from_fn(|i| m[t][at(i, j)]))
        };
        let u_cols = |t: usize| -> [[f64; N]; 2] {
            std::array::from_fn(|k| std::array::from_fn(|i| m[t][at(i, N + k)]))
        };
        Some(Self {
            h,
            f0: x_cols(0),
            f0_u: u_cols(0),
            d: [x_cols(1), x_cols(2)],
            d_u: [u_cols(1), u_cols(2)],
            quadratic,
            monomial_end,
            x_quadratic,
            x_quadratic_count,
            fused: fma_available(),
        })
    }

    /// Writes `∂x'/∂x = T_xx(λ)` into `f` (N × N) straight from the
    /// table, each column finished in registers (quadratic terms
    /// included) before it is stored.
    #[inline(always)]
    pub fn write_state_jacobian(&self, theta: &[f64], f: MatMut<'_, f64>) {
        if self.fused {
            self.write_state_jacobian_with::<true>(theta, f);
        } else {
            self.write_state_jacobian_with::<false>(theta, f);
        }
    }

    #[inline(always)]
    fn write_state_jacobian_with<const FUSED: bool>(&self, theta: &[f64], mut f: MatMut<'_, f64>) {
        let (l0, l1) = (theta[0], theta[1]);
        // The quadratic terms on x columns, in column order.
        let by_column = &self.x_quadratic[..self.x_quadratic_count];
        let mut next = 0;
        for j in 0..N {
            let (a, b, c) = (&self.f0[j], &self.d[0][j], &self.d[1][j]);
            let mut col = [0.0; N];
            for (o, ((&a, &b), &c)) in col.iter_mut().zip(a.iter().zip(b).zip(c)) {
                *o = madd::<FUSED>(l1, c, madd::<FUSED>(l0, b, a));
            }
            while next < by_column.len() && self.quadratic[by_column[next]].col == j {
                let qc = &self.quadratic[by_column[next]];
                let w = theta[qc.i] * theta[qc.j];
                for (o, &q) in col.iter_mut().zip(&qc.q) {
                    *o = madd::<FUSED>(w, q, *o);
                }
                next += 1;
            }
            match f.as_mut().col_mut(j).try_as_col_major_mut() {
                Some(dst) => dst.as_slice_mut().copy_from_slice(&col),
                None => {
                    for (i, &v) in col.iter().enumerate() {
                        f[(i, j)] = v;
                    }
                }
            }
        }
    }

    /// The map `x' = T_x(λ) [x; u]` and `∂x'/∂λ_p = ∂T_x/∂λ_p(λ) [x; u]`,
    /// sharing the products: `x' = T₀ z + λ₁ D₁ z + λ₂ D₂ z + λ₁² Q₁₁ z +
    /// λ₁λ₂ Q₁₂ z + λ₂² Q₂₂ z`, `∂x'/∂λ₁ = D₁ z + 2 λ₁ Q₁₁ z + λ₂ Q₁₂ z`,
    /// `∂x'/∂λ₂ = D₂ z + λ₁ Q₁₂ z + 2 λ₂ Q₂₂ z`.
    #[inline(always)]
    pub fn map_and_param_jacobian(
        &self,
        x: &[f64; N],
        u: &[f64],
        theta: &[f64],
    ) -> ([f64; N], [[f64; N]; 2]) {
        if self.fused {
            self.map_and_param_jacobian_with::<true>(x, u, theta)
        } else {
            self.map_and_param_jacobian_with::<false>(x, u, theta)
        }
    }

    #[inline(always)]
    fn map_and_param_jacobian_with<const FUSED: bool>(
        &self,
        x: &[f64; N],
        u: &[f64],
        theta: &[f64],
    ) -> ([f64; N], [[f64; N]; 2]) {
        let [t0, d0, d1] = self.linear_times_z::<FUSED>(x, u);
        // Q_g z for the three monomials, each in its own accumulator (an
        // index into an array of them would keep them in memory).
        let [e0, e1, e2] = self.monomial_end;
        let q00 = self.quadratic_times_z::<FUSED>(0, e0, x, u);
        let q01 = self.quadratic_times_z::<FUSED>(e0, e1, x, u);
        let q11 = self.quadratic_times_z::<FUSED>(e1, e2, x, u);
        let (l0, l1) = (theta[0], theta[1]);
        let (w00, w01, w11) = (l0 * l0, l0 * l1, l1 * l1);
        let mut next = [0.0; N];
        let mut dz = [[0.0; N]; 2];
        for r in 0..N {
            let quad = madd::<FUSED>(w11, q11[r], madd::<FUSED>(w01, q01[r], w00 * q00[r]));
            next[r] = madd::<FUSED>(l1, d1[r], madd::<FUSED>(l0, d0[r], t0[r])) + quad;
            dz[0][r] = d0[r] + madd::<FUSED>(l1, q01[r], 2.0 * l0 * q00[r]);
            dz[1][r] = d1[r] + madd::<FUSED>(2.0 * l1, q11[r], l0 * q01[r]);
        }
        (next, dz)
    }

    /// `T₀ z`, `D₁ z` and `D₂ z` in one pass over the columns of z: each
    /// product is added as soon as it is formed (three separate mat-vecs
    /// had LLVM form all products first and spill them to the stack),
    /// with even and odd columns in separate sums to halve the chains.
    #[inline(always)]
    fn linear_times_z<const FUSED: bool>(&self, x: &[f64; N], u: &[f64]) -> [[f64; N]; 3] {
        let mut even = [[0.0; N]; 3];
        let mut odd = [[0.0; N]; 3];
        let mut j = 0;
        while j + 2 <= N {
            add_columns::<FUSED, N>(&mut even, [&self.f0[j], &self.d[0][j], &self.d[1][j]], x[j]);
            add_columns::<FUSED, N>(
                &mut odd,
                [&self.f0[j + 1], &self.d[0][j + 1], &self.d[1][j + 1]],
                x[j + 1],
            );
            j += 2;
        }
        if j < N {
            add_columns::<FUSED, N>(&mut even, [&self.f0[j], &self.d[0][j], &self.d[1][j]], x[j]);
        }
        for (k, &uk) in u.iter().enumerate().take(2) {
            let cols = [&self.f0_u[k], &self.d_u[0][k], &self.d_u[1][k]];
            if k == 0 {
                add_columns::<FUSED, N>(&mut odd, cols, uk);
            } else {
                add_columns::<FUSED, N>(&mut even, cols, uk);
            }
        }
        for (e, o) in even.iter_mut().zip(&odd) {
            for (v, &w) in e.iter_mut().zip(o) {
                *v += w;
            }
        }
        even
    }

    /// `Σ q_c z[col_c]` over the quadratic columns `start..end`.
    #[inline(always)]
    fn quadratic_times_z<const FUSED: bool>(
        &self,
        start: usize,
        end: usize,
        x: &[f64; N],
        u: &[f64],
    ) -> [f64; N] {
        let mut acc = [0.0; N];
        for c in &self.quadratic[start..end] {
            let z = if c.col < N { x[c.col] } else { u[c.col - N] };
            for (a, &q) in acc.iter_mut().zip(&c.q) {
                *a = madd::<FUSED>(z, q, *a);
            }
        }
        acc
    }
}

/// `acc[t] += cols[t] · z` for the three products.
#[inline(always)]
fn add_columns<const FUSED: bool, const N: usize>(
    acc: &mut [[f64; N]; 3],
    cols: [&[f64; N]; 3],
    z: f64,
) {
    for (a, col) in acc.iter_mut().zip(cols) {
        for (v, &c) in a.iter_mut().zip(col) {
            *v = madd::<FUSED>(c, z, *v);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A chain `x₂ → x₁ → x₀` whose links are the parameters,
    /// `Â = λ₁ e₀e₁ᵀ + λ₂ e₁e₂ᵀ` (Â₀ = 0): `Â² = λ₁λ₂ e₀e₂ᵀ`, `Â³ = 0`, so
    /// RK4 gives exactly `T = I + hÂ + (h²/2) λ₁λ₂ e₀e₂ᵀ`, a mixed
    /// quadratic term on an x column. The table must reproduce `T`, the
    /// map and both parameter derivatives in closed form, with fused
    /// multiply–adds and with separate multiplies and adds (the arithmetic
    /// of a CPU without FMA).
    #[test]
    fn a_mixed_quadratic_term_matches_the_closed_form() {
        let h = 0.1;
        let entries = [(0, 1, 0, 1.0), (1, 2, 1, 1.0)];
        let table =
            StepTable::<3>::new(&[[0.0; 3]; 3], &entries, &[h / 4.0, h / 3.0, h / 2.0, h], h)
                .expect("degree two");
        assert_eq!(table.monomial_end, [0, 1, 1], "one λ₁λ₂ term, no squares");
        for fused in [true, false] {
            let t = StepTable {
                fused,
                ..table.clone()
            };
            check_mixed_chain(&t, h);
        }
    }

    fn check_mixed_chain(t: &StepTable<3>, h: f64) {
        let (l0, l1) = (0.3, -0.7);
        let theta = [l0, l1];
        let mut f = faer::Mat::<f64>::zeros(3, 3);
        t.write_state_jacobian(&theta, f.as_mut());
        let c = h * h / 2.0;
        let want = [
            [1.0, h * l0, c * l0 * l1],
            [0.0, 1.0, h * l1],
            [0.0, 0.0, 1.0],
        ];
        for (i, row) in want.iter().enumerate() {
            for (j, &w) in row.iter().enumerate() {
                assert!(
                    (f[(i, j)] - w).abs() < 1e-15,
                    "F({i}, {j}) = {} vs {w}",
                    f[(i, j)]
                );
            }
        }
        let x = [0.5, -1.5, 2.0];
        let (next, dz) = t.map_and_param_jacobian(&x, &[0.0, 0.0], &theta);
        let next_want = [
            x[0] + h * l0 * x[1] + c * l0 * l1 * x[2],
            x[1] + h * l1 * x[2],
            x[2],
        ];
        let d0_want = [h * x[1] + c * l1 * x[2], 0.0, 0.0];
        let d1_want = [c * l0 * x[2], h * x[2], 0.0];
        for r in 0..3 {
            assert!((next[r] - next_want[r]).abs() < 1e-15, "x'[{r}]");
            assert!((dz[0][r] - d0_want[r]).abs() < 1e-15, "∂x'[{r}]/∂λ₁");
            assert!((dz[1][r] - d1_want[r]).abs() < 1e-15, "∂x'[{r}]/∂λ₂");
        }
    }
}
