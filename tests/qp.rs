//! The dense Goldfarb–Idnani solver against a second method (enumeration of active sets) on small
//! random QPs, its failure modes, the Cholesky it rests on, and the elastic form of a QP (the
//! relaxation in one solve) against bisection on the share.

mod common;

use rand::Rng;
use twin::control::qp::active_set::cholesky_lower;
use twin::control::qp::{ActiveSet, MpcQp, QpSolver, QpStatus, RowTag};

/// Solves min ½xᵀHx + cᵀx s.t. rows `act` of A x = b by the KKT system (Gaussian elimination);
/// returns x and the multipliers.
fn equality_qp(
    h: &[f64],
    c: &[f64],
    a: &[Vec<f64>],
    b: &[f64],
    act: &[usize],
) -> Option<(Vec<f64>, Vec<f64>)> {
    let n = c.len();
    let k = act.len();
    let dim = n + k;
    let mut m = vec![vec![0.0; dim + 1]; dim];
    for i in 0..n {
        for j in 0..n {
            m[i][j] = h[i * n + j];
        }
        m[i][dim] = -c[i];
        for (t, &r) in act.iter().enumerate() {
            m[i][n + t] = a[r][i];
            m[n + t][i] = a[r][i];
        }
    }
    for (t, &r) in act.iter().enumerate() {
        m[n + t][dim] = b[r];
    }
    for col in 0..dim {
        let piv = (col..dim).max_by(|&x, &y| m[x][col].abs().total_cmp(&m[y][col].abs()))?;
        if m[piv][col].abs() < 1e-12 {
            return None;
        }
        m.swap(col, piv);
        let pivot_row = m[col].clone();
        for (r, row) in m.iter_mut().enumerate() {
            if r != col {
                let f = row[col] / pivot_row[col];
                for (v, p) in row.iter_mut().zip(&pivot_row).skip(col) {
                    *v -= f * p;
                }
            }
        }
    }
    let sol: Vec<f64> = (0..dim).map(|i| m[i][dim] / m[i][i]).collect();
    Some((sol[..n].to_vec(), sol[n..].to_vec()))
}

/// The KKT point by enumerating every subset of rows (second method, tiny problems only).
fn brute_force(h: &[f64], c: &[f64], a: &[Vec<f64>], b: &[f64]) -> Option<Vec<f64>> {
    let m = b.len();
    let mut best: Option<(f64, Vec<f64>)> = None;
    for mask in 0u32..(1 << m) {
        let act: Vec<usize> = (0..m).filter(|i| mask >> i & 1 == 1).collect();
        if act.len() > c.len() {
            continue;
        }
        let Some((x, lam)) = equality_qp(h, c, a, b, &act) else {
            continue;
        };
        // KKT of aᵢᵀx ≤ bᵢ: Hx + c + Aᵀλ = 0 with λ ≥ 0 (the system above).
        if lam.iter().any(|l| *l < -1e-9) {
            continue;
        }
        let feasible =
            (0..m).all(|i| a[i].iter().zip(&x).map(|(p, q)| p * q).sum::<f64>() <= b[i] + 1e-9);
        if !feasible {
            continue;
        }
        let n = c.len();
        let f: f64 = (0..n)
            .map(|i| x[i] * (0.5 * (0..n).map(|j| h[i * n + j] * x[j]).sum::<f64>() + c[i]))
            .sum();
        if best.as_ref().is_none_or(|(bf, _)| f < *bf) {
            best = Some((f, x));
        }
    }
    best.map(|(_, x)| x)
}

/// H = GᵀG + 0.1 I, G with entries uniform in [−1, 1] (n × n, row-major).
fn random_spd(rng: &mut impl Rng, n: usize) -> Vec<f64> {
    let g: Vec<f64> = (0..n * n).map(|_| rng.random_range(-1.0..1.0)).collect();
    let mut h = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..n {
            h[i * n + j] = (0..n).map(|k| g[k * n + i] * g[k * n + j]).sum::<f64>()
                + if i == j { 0.1 } else { 0.0 };
        }
    }
    h
}

#[test]
fn goldfarb_idnani_matches_active_set_enumeration() {
    let mut rng = common::rng(7);
    let mut solver = ActiveSet::new();
    let mut compared = 0;
    let mut with_active = 0;
    for _ in 0..400 {
        let n = rng.random_range(2..=4);
        let m = rng.random_range(1..=6);
        let h = random_spd(&mut rng, n);
        let c: Vec<f64> = (0..n).map(|_| rng.random_range(-2.0..2.0)).collect();
        let x_feas: Vec<f64> = (0..n).map(|_| rng.random_range(-0.5..0.5)).collect();
        let a: Vec<Vec<f64>> = (0..m)
            .map(|_| (0..n).map(|_| rng.random_range(-1.0..1.0)).collect())
            .collect();
        let b: Vec<f64> = a
            .iter()
            .map(|r| {
                r.iter().zip(&x_feas).map(|(p, q)| p * q).sum::<f64>() + rng.random_range(0.0..0.5)
            })
            .collect();
        let flat: Vec<f64> = a.iter().flatten().copied().collect();
        let big = vec![1e6; n];
        let lb: Vec<f64> = big.iter().map(|v| -v).collect();
        let mut x = vec![0.0; n];
        let st = solver.solve_dense(&h, &c, &flat, &b, &lb, &big, &mut x);
        assert_eq!(st.status, QpStatus::Solved);
        let reference = brute_force(&h, &c, &a, &b).expect("feasible by construction");
        for (p, q) in x.iter().zip(&reference) {
            assert!(
                (p - q).abs() < 1e-8,
                "GI {x:?} vs enumeration {reference:?}"
            );
        }
        compared += 1;
        if st.active > 0 {
            with_active += 1;
        }
    }
    assert_eq!(compared, 400);
    assert!(
        with_active > 100,
        "only {with_active} instances had active rows"
    );
}

#[test]
fn infeasible_and_bad_problems_do_not_panic() {
    let mut s = ActiveSet::new();
    let h = [1.0, 0.0, 0.0, 1.0];
    let c = [0.0, 0.0];
    // x₀ ≤ −1 and −x₀ ≤ −1 (x₀ ≥ 1): infeasible.
    let a = [1.0, 0.0, -1.0, 0.0];
    let b = [-1.0, -1.0];
    let inf = [1e6, 1e6];
    let ninf = [-1e6, -1e6];
    let mut x = [0.0; 2];
    let st = s.solve_dense(&h, &c, &a, &b, &ninf, &inf, &mut x);
    assert_eq!(st.status, QpStatus::Infeasible);
    assert!(x.iter().all(|v| v.is_finite()));
    // Bounds contradicting a row.
    let st = s.solve_dense(&h, &c, &a[..2], &b[..1], &[0.0, 0.0], &inf, &mut x);
    assert_eq!(st.status, QpStatus::Infeasible);
    // Not positive definite.
    let st = s.solve_dense(&[1.0, 0.0, 0.0, -1.0], &c, &[], &[], &ninf, &inf, &mut x);
    assert_eq!(st.status, QpStatus::NumericalError);
    // NaN data.
    let st = s.solve_dense(&h, &[f64::NAN, 0.0], &[], &[], &ninf, &inf, &mut x);
    assert_eq!(st.status, QpStatus::NumericalError);
    assert!(x.iter().all(|v| v.is_finite()));
}

/// The Cholesky factor, L⁻¹ and the unconstrained minimum −L⁻ᵀL⁻¹c, one dot product per entry
/// summed in order (the solver's code before its tiles; the reference of the next test).
fn plain_unconstrained_minimum(h: &[f64], c: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let n = c.len();
    let mut l = h.to_vec();
    for j in 0..n {
        let d = l[j * n + j] - l[j * n..j * n + j].iter().map(|v| v * v).sum::<f64>();
        let d = d.sqrt();
        l[j * n + j] = d;
        for i in j + 1..n {
            let s = l[i * n + j] - (0..j).map(|k| l[i * n + k] * l[j * n + k]).sum::<f64>();
            l[i * n + j] = s / d;
        }
    }
    // Y = L⁻¹ column by column by forward substitution.
    let mut y = vec![0.0; n * n];
    for col in 0..n {
        for k in col..n {
            let acc: f64 = (col..k).map(|i| l[k * n + i] * y[i * n + col]).sum();
            let rhs = if k == col { 1.0 } else { 0.0 };
            y[k * n + col] = (rhs - acc) / l[k * n + k];
        }
    }
    let d: Vec<f64> = (0..n)
        .map(|k| (0..=k).map(|i| y[k * n + i] * c[i]).sum::<f64>())
        .collect();
    let mut x = vec![0.0; n];
    for k in 0..n {
        for (i, xi) in x.iter_mut().enumerate().take(k + 1) {
            *xi -= y[k * n + i] * d[k];
        }
    }
    (l, x)
}

/// The tiles of the factorisation (eight sums in flight) change no bit: L and the
/// unconstrained minimum equal those of one dot product per entry, at sizes below, at and
/// between multiples of the tile (the MPC's QPs have n = 30 and 31).
#[test]
fn the_tiled_factorisation_is_bit_for_bit_the_plain_one() {
    let mut rng = common::rng(23);
    for n in [1, 2, 7, 8, 9, 15, 16, 17, 24, 30, 31, 40] {
        for _ in 0..5 {
            let h = random_spd(&mut rng, n);
            let c: Vec<f64> = (0..n).map(|_| rng.random_range(-2.0..2.0)).collect();
            let (l_plain, x_plain) = plain_unconstrained_minimum(&h, &c);
            let mut l = h.clone();
            assert!(cholesky_lower(&mut l, n));
            for i in 0..n {
                for j in 0..=i {
                    assert_eq!(
                        l[i * n + j].to_bits(),
                        l_plain[i * n + j].to_bits(),
                        "n = {n}: L({i}, {j})"
                    );
                }
            }
            // Bounds far away: the solution is the unconstrained minimum, in 0 iterations.
            let (lb, ub) = (vec![-1e9; n], vec![1e9; n]);
            let mut x = vec![0.0; n];
            let st = ActiveSet::new().solve_dense(&h, &c, &[], &[], &lb, &ub, &mut x);
            assert_eq!((st.status, st.iterations), (QpStatus::Solved, 0));
            for (i, (p, q)) in x.iter().zip(&x_plain).enumerate() {
                assert_eq!(p.to_bits(), q.to_bits(), "n = {n}: x[{i}] {p} vs {q}");
            }
        }
    }
}

/// At the MPC's sizes (where the tiles of Jᵀn are used), with general rows and bounds active:
/// the solution is a KKT point (the equality QP of its active rows gives it back, with
/// multipliers ≥ 0).
#[test]
fn solutions_at_the_mpc_size_are_kkt_points() {
    let mut rng = common::rng(29);
    let mut solver = ActiveSet::new();
    let mut active_seen = 0;
    for trial in 0..40 {
        let n = if trial % 2 == 0 { 30 } else { 31 };
        let m = 20;
        let h = random_spd(&mut rng, n);
        let c: Vec<f64> = (0..n).map(|_| rng.random_range(-3.0..3.0)).collect();
        let a: Vec<Vec<f64>> = (0..m)
            .map(|_| (0..n).map(|_| rng.random_range(-1.0..1.0)).collect())
            .collect();
        // Feasible at 0.
        let b: Vec<f64> = (0..m).map(|_| rng.random_range(0.05..0.5)).collect();
        let (lb, ub) = (vec![-0.3; n], vec![0.3; n]);
        let flat: Vec<f64> = a.iter().flatten().copied().collect();
        let mut x = vec![0.0; n];
        let st = solver.solve_dense(&h, &c, &flat, &b, &lb, &ub, &mut x);
        assert_eq!(st.status, QpStatus::Solved);
        // Every row and bound as a row of one system; the active ones by their slack.
        let mut rows = a.clone();
        let mut rhs = b.clone();
        for i in 0..n {
            let mut e = vec![0.0; n];
            e[i] = 1.0;
            rows.push(e.clone());
            rhs.push(ub[i]);
            e[i] = -1.0;
            rows.push(e);
            rhs.push(-lb[i]);
        }
        let slack = |r: &Vec<f64>, v: f64| v - r.iter().zip(&x).map(|(p, q)| p * q).sum::<f64>();
        assert!(rows.iter().zip(&rhs).all(|(r, &v)| slack(r, v) > -1e-9));
        let act: Vec<usize> = (0..rows.len())
            .filter(|&i| slack(&rows[i], rhs[i]) < 1e-9)
            .collect();
        assert_eq!(act.len(), st.active, "trial {trial}");
        active_seen += act.len();
        let (x_eq, lam) = equality_qp(&h, &c, &rows, &rhs, &act).expect("independent rows");
        assert!(lam.iter().all(|l| *l > -1e-8), "trial {trial}: {lam:?}");
        for (p, q) in x.iter().zip(&x_eq) {
            assert!((p - q).abs() < 1e-8, "trial {trial}");
        }
    }
    assert!(active_seen > 100, "only {active_seen} active rows in all");
}

#[test]
fn cholesky_reproduces_the_matrix() {
    let mut rng = common::rng(3);
    let n = 7;
    let g: Vec<f64> = (0..n * n).map(|_| rng.random_range(-1.0..1.0)).collect();
    let mut h = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..n {
            h[i * n + j] = (0..n).map(|k| g[k * n + i] * g[k * n + j]).sum::<f64>()
                + if i == j { 0.5 } else { 0.0 };
        }
    }
    let mut l = h.clone();
    assert!(cholesky_lower(&mut l, n));
    for i in 0..n {
        for j in 0..=i {
            let v: f64 = (0..=j).map(|k| l[i * n + k] * l[j * n + k]).sum();
            assert!((v - h[i * n + j]).abs() < 1e-12);
        }
    }
}

/// Degenerate rows (duplicates, rows that are sums of others, several rows through the optimum)
/// must not make the dual method fail.
#[test]
fn degenerate_rows_are_handled() {
    let mut rng = common::rng(9);
    let mut solver = ActiveSet::new();
    for _ in 0..200 {
        let n = 3;
        let h = [2.0, 0.3, 0.0, 0.3, 1.0, 0.1, 0.0, 0.1, 1.5];
        let c: Vec<f64> = (0..n).map(|_| rng.random_range(-3.0..3.0)).collect();
        let base: Vec<Vec<f64>> = (0..3)
            .map(|_| (0..n).map(|_| rng.random_range(-1.0..1.0)).collect())
            .collect();
        let bb: Vec<f64> = (0..3).map(|_| rng.random_range(-0.2..0.3)).collect();
        // Rows: the base rows, each duplicated, plus the sum of the first two (b summed too:
        // it passes through the intersection of their boundaries).
        let mut a: Vec<Vec<f64>> = Vec::new();
        let mut b = Vec::new();
        for (r, v) in base.iter().zip(&bb) {
            a.push(r.clone());
            b.push(*v);
            a.push(r.clone());
            b.push(*v);
        }
        a.push((0..n).map(|k| base[0][k] + base[1][k]).collect());
        b.push(bb[0] + bb[1]);
        let flat: Vec<f64> = a.iter().flatten().copied().collect();
        let big = vec![1e6; n];
        let lb: Vec<f64> = big.iter().map(|v| -v).collect();
        let mut x = vec![0.0; n];
        let st = solver.solve_dense(&h, &c, &flat, &b, &lb, &big, &mut x);
        if st.status == QpStatus::Infeasible {
            // Only possible if the base rows are infeasible, which the enumeration would show.
            assert!(brute_force(&h, &c, &base, &bb).is_none());
            continue;
        }
        assert_eq!(st.status, QpStatus::Solved);
        let reference = brute_force(&h, &c, &base, &bb).expect("feasible");
        for (p, q) in x.iter().zip(&reference) {
            assert!(
                (p - q).abs() < 1e-8,
                "GI {x:?} vs enumeration {reference:?}"
            );
        }
    }
}

/// A random QP in n ≤ 4 variables with bounds ±2, and a "braking" point x_b inside the bounds:
/// its relaxation column dᵢ = max(0, aᵢ·x_b − bᵢ), so that λ = 1 makes x_b feasible.
fn random_relaxable_qp(rng: &mut impl Rng) -> (MpcQp, Vec<f64>) {
    let n = rng.random_range(2..=4);
    let m = rng.random_range(2..=6);
    let h = random_spd(rng, n);
    let a: Vec<f64> = (0..m * n).map(|_| rng.random_range(-1.0..1.0)).collect();
    let b: Vec<f64> = (0..m).map(|_| rng.random_range(-1.0..0.5)).collect();
    let xb: Vec<f64> = (0..n).map(|_| rng.random_range(-1.5..1.5)).collect();
    let d: Vec<f64> = (0..m)
        .map(|i| {
            let ax: f64 = (0..n).map(|k| a[i * n + k] * xb[k]).sum();
            (ax - b[i]).max(0.0)
        })
        .collect();
    let qp = MpcQp {
        n,
        h,
        c: (0..n).map(|_| rng.random_range(-2.0..2.0)).collect(),
        a,
        b,
        tags: (0..m).map(|i| RowTag(i as u32 + 1)).collect(),
        lb: vec![-2.0; n],
        ub: vec![2.0; n],
        ..MpcQp::default()
    };
    (qp, d)
}

/// The plain QP with every row raised by `share` of its relaxation: (status, x).
fn plain_at(qp: &MpcQp, d: &[f64], share: f64) -> (QpStatus, Vec<f64>) {
    let b: Vec<f64> = qp.b.iter().zip(d).map(|(b, d)| b + share * d).collect();
    let mut x = vec![0.0; qp.n];
    let st = ActiveSet::new().solve_dense(&qp.h, &qp.c, &qp.a, &b, &qp.lb, &qp.ub, &mut x);
    (st.status, x)
}

/// The elastic QP (`MpcQp::make_elastic`, the controller's penalty 1e6) in one solve: λ = 0 and
/// the plain solution where the plain QP is feasible; otherwise λ is the least feasible share
/// (50 bisections of the plain QP find it) and x the plain QP's solution at that share.
#[test]
fn the_elastic_qp_takes_the_least_share_that_makes_it_feasible() {
    let mut rng = common::rng(11);
    let (mut feasible, mut relaxed) = (0, 0);
    for _ in 0..400 {
        let (plain, d) = random_relaxable_qp(&mut rng);
        let n0 = plain.n;
        let mut qp = plain.clone();
        qp.make_elastic(&d, 1e6);
        assert_eq!(qp.n, n0 + 1);
        let mut x = vec![0.0; qp.n];
        let st = ActiveSet::new().solve(&qp, &mut x);
        assert_eq!(st.status, QpStatus::Solved, "elastic QPs are feasible");
        assert!(qp.max_violation(&x) < 1e-9);
        let share = qp.share(&x);
        let (status0, x0) = plain_at(&plain, &d, 0.0);
        if status0 == QpStatus::Solved {
            feasible += 1;
            assert!(share < 1e-9, "relaxed a feasible QP by {share}");
            for (p, q) in x.iter().zip(&x0) {
                assert!((p - q).abs() < 1e-8, "{x:?} against the plain {x0:?}");
            }
            continue;
        }
        relaxed += 1;
        let (mut lo, mut hi) = (0.0f64, 1.0f64);
        for _ in 0..50 {
            let mid = 0.5 * (lo + hi);
            if plain_at(&plain, &d, mid).0 == QpStatus::Solved {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        assert!(
            (share - hi).abs() < 1e-6,
            "share {share} against the least feasible {hi}"
        );
        // At λ itself the rows may leave a single point, which round-off can lose.
        let (st_at, x_at) = plain_at(&plain, &d, share + 1e-9);
        assert_eq!(st_at, QpStatus::Solved);
        for (p, q) in x.iter().zip(&x_at) {
            assert!(
                (p - q).abs() < 1e-5,
                "{x:?} against {x_at:?} at λ = {share}"
            );
        }
    }
    assert!(
        feasible > 50 && relaxed > 50,
        "{feasible} feasible, {relaxed} relaxed"
    );
}

/// A QP made elastic twice keeps one share variable and takes the second relaxation column.
#[test]
fn making_a_qp_elastic_again_rewrites_its_column() {
    let mut rng = common::rng(12);
    let (mut qp, d) = random_relaxable_qp(&mut rng);
    let (n0, m) = (qp.n, qp.rows());
    let h0 = qp.h.clone();
    qp.make_elastic(&d, 1e6);
    let zeros = vec![0.0; m];
    qp.make_elastic(&zeros, 1e6);
    assert_eq!(qp.n, n0 + 1);
    for i in 0..m {
        assert_eq!(qp.row(i)[n0], 0.0);
    }
    for r in 0..n0 {
        assert_eq!(
            &qp.h[r * (n0 + 1)..r * (n0 + 1) + n0],
            &h0[r * n0..(r + 1) * n0]
        );
    }
    assert_eq!((qp.lb[n0], qp.ub[n0]), (0.0, 1.0));
}
