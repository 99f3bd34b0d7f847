//! Behaviour of the force-sharing methods on random, well-posed problems and on the edge cases
//! (infeasible loads, planar moment arms, units that carry no force, bad input).

use super::qp::SolveOptions;
use super::*;

/// SplitMix64: a small deterministic generator, so the tests need no dependency.
struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn unit_vector(&mut self) -> [f64; 3] {
        loop {
            let v = [self.uniform(-1.0, 1.0), self.uniform(-1.0, 1.0), self.uniform(-1.0, 1.0)];
            let n = norm3(v);
            if n > 0.1 && n <= 1.0 {
                return v.map(|c| c / n);
            }
        }
    }
}

/// Owned data of a stress problem.
#[derive(Clone, Debug)]
struct Owned {
    arms: Vec<[f64; 3]>,
    q: [f64; 3],
    pcsa: Vec<f64>,
    fmax: Vec<f64>,
}

impl Owned {
    fn view(&self) -> SharingProblem<'_> {
        SharingProblem {
            moment_arms_mm: &self.arms,
            external_moment_nmm: self.q,
            pcsa_mm2: &self.pcsa,
            max_force_n: &self.fmax,
            stability: None,
            shear_penalty: None,
            min_activation: &[],
        }
    }
    fn n(&self) -> usize {
        self.arms.len()
    }
}

/// n units, moment arms 5–40 mm in random directions, PCSA 2–60 cm², f_max = 0.33 MPa·PCSA·f_l with
/// f_l in [0.5, 1], and q = −R f_target: feasible by construction. f_target pulls along a random
/// direction e: units with eᵀrᵢ > 0 at load·U(0.7, 1)·f_max, the others at load·U(0, 0.1)·f_max, so that
/// with load near 1 the moment approaches what the muscles can give and upper bounds become active.
fn random_problem(rng: &mut Rng, n: usize, load: f64) -> Owned {
    let arms: Vec<[f64; 3]> = (0..n).map(|_| rng.unit_vector().map(|c| c * rng.uniform(5.0, 40.0))).collect();
    let pcsa: Vec<f64> = (0..n).map(|_| rng.uniform(200.0, 6000.0)).collect();
    let fmax: Vec<f64> = pcsa.iter().map(|a| 0.33 * a * rng.uniform(0.5, 1.0)).collect();
    let e = rng.unit_vector();
    let mut q = [0.0; 3];
    for i in 0..n {
        let share = if dot(e, arms[i]) > 0.0 { rng.uniform(0.7, 1.0) } else { rng.uniform(0.0, 0.1) };
        let f = fmax[i] * load * share;
        for k in 0..3 {
            q[k] -= arms[i][k] * f;
        }
    }
    Owned { arms, q, pcsa, fmax }
}

fn rel_diff(a: &[f64], b: &[f64]) -> f64 {
    let d: f64 = a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f64>().sqrt();
    let s: f64 = a.iter().map(|x| x * x).sum::<f64>().sqrt().max(b.iter().map(|x| x * x).sum::<f64>().sqrt());
    if s == 0.0 {
        d
    } else {
        d / s
    }
}

fn residual(arms: &[[f64; 3]], f: &[f64], q: [f64; 3]) -> ([f64; 3], f64) {
    let mut r = q;
    let mut scale = norm3(q);
    for (a, &fi) in arms.iter().zip(f) {
        for k in 0..3 {
            r[k] += a[k] * fi;
        }
        scale += norm3(*a) * fi.abs();
    }
    (r, scale)
}

/// Bounds hold exactly, equilibrium to 1e-7 of the moments involved, and the reported residual is true.
fn assert_valid(arms: &[[f64; 3]], q: [f64; 3], upper: &[f64], s: &SharingSolution) {
    for (i, (&f, &u)) in s.forces_n.iter().zip(upper).enumerate() {
        assert!(f >= 0.0 && f <= u, "force {i} = {f} outside [0, {u}]");
    }
    let (r, scale) = residual(arms, &s.forces_n, q);
    assert!(norm3(r) <= 1e-7 * scale, "equilibrium residual {} for moments of size {scale}", norm3(r));
    assert!((norm3(r) - s.moment_residual_nmm).abs() <= 1e-9 * scale);
}

/// Solves a 3×3 system by Gaussian elimination with partial pivoting.
fn solve3(mut a: [[f64; 3]; 3], mut b: [f64; 3]) -> [f64; 3] {
    for c in 0..3 {
        let p = (c..3).max_by(|&i, &j| a[i][c].abs().total_cmp(&a[j][c].abs())).unwrap();
        a.swap(c, p);
        b.swap(c, p);
        for r in c + 1..3 {
            let w = a[r][c] / a[c][c];
            for k in c..3 {
                a[r][k] -= w * a[c][k];
            }
            b[r] -= w * b[c];
        }
    }
    let mut x = [0.0; 3];
    for r in (0..3).rev() {
        let mut v = b[r];
        for k in r + 1..3 {
            v -= a[r][k] * x[k];
        }
        x[r] = v / a[r][r];
    }
    x
}

/// The moment equation's multipliers λ of the stress criterion, by least squares over the free
/// units (at their optimum Eᵢfᵢ = rᵢ·λ, E = 1/PCSA²): Σ rᵢrᵢᵀ λ = Σ rᵢ Eᵢfᵢ.
fn free_unit_multipliers(o: &Owned, forces_n: &[f64], free: &[usize]) -> [f64; 3] {
    let mut g = [[0.0; 3]; 3];
    let mut rhs = [0.0; 3];
    for &i in free {
        let e = 1.0 / (o.pcsa[i] * o.pcsa[i]);
        for a in 0..3 {
            rhs[a] += o.arms[i][a] * e * forces_n[i];
            for b in 0..3 {
                g[a][b] += o.arms[i][a] * o.arms[i][b];
            }
        }
    }
    solve3(g, rhs)
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[test]
fn null_space_and_direct_give_the_same_forces_on_random_problems() {
    let mut rng = Rng(1);
    let (mut worst_raw, mut worst_polished) = (0.0f64, 0.0f64);
    let (mut with_upper, mut with_lower, mut no_qp, mut count, mut resolved) = (0, 0, 0, 0, 0);
    let raw = SolveOptions { polish: false };
    for k in 0..300 {
        let load = [0.3, 0.7, 0.97][k % 3];
        let o = random_problem(&mut rng, 10, load);
        let p = o.view();
        let ns = share_stress(&p, QpAlgorithm::NullSpace).unwrap();
        let di = share_stress(&p, QpAlgorithm::Direct).unwrap();
        assert_valid(&o.arms, o.q, &o.fmax, &ns);
        assert_valid(&o.arms, o.q, &o.fmax, &di);
        assert!(ns.polished && di.polished, "problem {k}: polish failed");
        assert_eq!(ns.active_lower, di.active_lower, "problem {k}");
        assert_eq!(ns.active_upper, di.active_upper, "problem {k}");
        worst_polished = worst_polished.max(rel_diff(&ns.forces_n, &di.forces_n));
        let ns_raw = share_stress_with(&p, QpAlgorithm::NullSpace, &raw).unwrap();
        let di_raw = share_stress_with(&p, QpAlgorithm::Direct, &raw).unwrap();
        assert_valid(&o.arms, o.q, &o.fmax, &ns_raw);
        assert_valid(&o.arms, o.q, &o.fmax, &di_raw);
        worst_raw = worst_raw.max(rel_diff(&ns_raw.forces_n, &di_raw.forces_n));
        with_upper += ns.active_upper.iter().any(|&b| b) as usize;
        with_lower += ns.active_lower.iter().any(|&b| b) as usize;
        no_qp += (ns.qp_iterations == 0) as usize;
        resolved += (ns.qp_solves == 2) as usize + (di.qp_solves == 2) as usize;
        count += 1;
    }
    println!(
        "stress, {count} random problems (10 units): NullSpace vs Direct max relative difference \
         {worst_raw:.2e} without polish, {worst_polished:.2e} with; {with_lower} with a unit at 0, \
         {with_upper} with a unit at f_max, {no_qp} solved by the bound-free optimum; \
         {resolved} of {} QPs needed the tight re-solve", 2 * count
    );
    assert!(worst_raw < 1e-6, "raw interior-point answers differ by {worst_raw:e}");
    assert!(worst_polished < 1e-10, "polished answers differ by {worst_polished:e}");
    assert!(with_upper > count / 5, "too few problems with an active upper bound ({with_upper})");
}

#[test]
fn returned_forces_satisfy_the_kkt_conditions_of_minimum_stress() {
    // Independent optimality check from the outputs alone: on the free set fᵢ/PCSAᵢ² = rᵢᵀλ for one λ,
    // rᵢᵀλ ≤ 0 where fᵢ = 0, and rᵢᵀλ ≥ f_max,i/PCSAᵢ² where fᵢ = f_max,i.
    let mut rng = Rng(7);
    for k in 0..200 {
        let o = random_problem(&mut rng, 10, [0.4, 0.9][k % 2]);
        for alg in [QpAlgorithm::NullSpace, QpAlgorithm::Direct] {
            let s = share_stress(&o.view(), alg).unwrap();
            let free: Vec<usize> = (0..o.n()).filter(|&i| !s.active_lower[i] && !s.active_upper[i]).collect();
            if free.len() < 3 {
                continue;
            }
            let e = |i: usize| 1.0 / (o.pcsa[i] * o.pcsa[i]);
            let lambda = free_unit_multipliers(&o, &s.forces_n, &free);
            let stat_scale = free.iter().map(|&i| e(i) * s.forces_n[i]).fold(0.0, f64::max);
            for &i in &free {
                let mismatch = (e(i) * s.forces_n[i] - dot(o.arms[i], lambda)).abs();
                assert!(mismatch <= 1e-8 * stat_scale, "problem {k}: stationarity off by {mismatch:e}");
            }
            for i in 0..o.n() {
                let rl = dot(o.arms[i], lambda);
                if s.active_lower[i] {
                    assert!(rl <= 1e-8 * stat_scale, "problem {k}: unit {i} at 0 wants to pull ({rl:e})");
                }
                if s.active_upper[i] {
                    assert!(rl >= e(i) * o.fmax[i] - 1e-8 * stat_scale, "problem {k}: unit {i} at f_max wants less");
                }
            }
        }
    }
}

#[test]
fn bound_free_optimum_is_the_answer_when_it_respects_the_bounds() {
    // f = E⁻¹Rᵀλ with λ = (0, 0, c) and every rᵢ,z > 0 is positive; choose q = −R f so that this f is
    // the bound-free optimum, and c so that it stays below half of f_max
    let mut rng = Rng(3);
    let arms: Vec<[f64; 3]> =
        (0..10).map(|_| [rng.uniform(-20.0, 20.0), rng.uniform(-20.0, 20.0), rng.uniform(5.0, 40.0)]).collect();
    let pcsa: Vec<f64> = (0..10).map(|_| rng.uniform(200.0, 6000.0)).collect();
    let fmax: Vec<f64> = pcsa.iter().map(|a| 0.33 * a).collect();
    let shape: Vec<f64> = (0..10).map(|i| pcsa[i] * pcsa[i] * arms[i][2]).collect();
    let c = (0..10).map(|i| 0.5 * fmax[i] / shape[i]).fold(f64::INFINITY, f64::min);
    let mut q = [0.0; 3];
    for i in 0..10 {
        for k in 0..3 {
            q[k] -= arms[i][k] * c * shape[i];
        }
    }
    let p = SharingProblem { moment_arms_mm: &arms, external_moment_nmm: q, pcsa_mm2: &pcsa, max_force_n: &fmax, stability: None, shear_penalty: None, min_activation: &[] };
    let ns = share_stress(&p, QpAlgorithm::NullSpace).unwrap();
    assert_eq!(ns.qp_iterations, 0);
    assert_eq!(ns.qp_status, None);
    assert!(ns.active_lower.iter().chain(&ns.active_upper).all(|&b| !b));
    // f₀ = E⁻¹Rᵀ(R E⁻¹ Rᵀ)⁻¹(−q), computed here independently
    let mut g = [[0.0; 3]; 3];
    for i in 0..10 {
        for a in 0..3 {
            for b in 0..3 {
                g[a][b] += arms[i][a] * arms[i][b] * pcsa[i] * pcsa[i];
            }
        }
    }
    let lambda = solve3(g, q.map(|c| -c));
    let f0: Vec<f64> = (0..10).map(|i| pcsa[i] * pcsa[i] * dot(arms[i], lambda)).collect();
    assert!(rel_diff(&ns.forces_n, &f0) < 1e-13, "{:e}", rel_diff(&ns.forces_n, &f0));
    let di = share_stress(&p, QpAlgorithm::Direct).unwrap();
    assert!(di.qp_iterations > 0);
    assert!(rel_diff(&di.forces_n, &f0) < 1e-12);
}

#[test]
fn huge_external_moment_is_reported_infeasible_with_the_unbalanced_moment() {
    let mut rng = Rng(11);
    for _ in 0..20 {
        let mut o = random_problem(&mut rng, 10, 0.5);
        o.q = o.q.map(|c| 100.0 * c);
        let capacity: f64 = (0..10).map(|i| norm3(o.arms[i]) * o.fmax[i]).sum();
        for alg in [QpAlgorithm::NullSpace, QpAlgorithm::Direct] {
            match share_stress(&o.view(), alg) {
                Err(SharingError::Infeasible { message, unbalanced_moment_nmm }) => {
                    let u = norm3(unbalanced_moment_nmm);
                    // R f + q with f in bounds: |q| − capacity ≤ |unbalanced| ≤ |q| (f = 0)
                    assert!(u <= norm3(o.q) * (1.0 + 1e-9) && u >= norm3(o.q) - capacity, "{message}");
                    assert!(dot(unbalanced_moment_nmm, o.q) > 0.0, "the unbalanced moment is the load's");
                    assert!(message.contains("unbalanced moment") && message.contains("along"), "{message}");
                }
                other => panic!("expected Infeasible, got {other:?}"),
            }
        }
    }
}

#[test]
fn barely_infeasible_load_is_refused_and_barely_feasible_accepted() {
    // one muscle along z only: q_z = −r f_max·(1 ± 1e-4)
    let arms = vec![[0.0, 0.0, 20.0], [10.0, 0.0, 0.0], [-10.0, 0.0, 0.0], [0.0, 10.0, 0.0], [0.0, -10.0, 0.0]];
    let pcsa = vec![1000.0; 5];
    let fmax = vec![300.0; 5];
    for (factor, feasible) in [(1.0 - 1e-4, true), (1.0 + 1e-4, false)] {
        let q = [0.0, 0.0, -20.0 * 300.0 * factor];
        let p = SharingProblem { moment_arms_mm: &arms, external_moment_nmm: q, pcsa_mm2: &pcsa, max_force_n: &fmax, stability: None, shear_penalty: None, min_activation: &[] };
        for alg in [QpAlgorithm::NullSpace, QpAlgorithm::Direct] {
            let r = share_stress(&p, alg);
            assert_eq!(r.is_ok(), feasible, "factor {factor}, {alg:?}: {r:?}");
            if let Err(SharingError::Infeasible { unbalanced_moment_nmm, .. }) = r {
                assert!((unbalanced_moment_nmm[2] - q[2] - 6000.0).abs() < 1e-3, "{unbalanced_moment_nmm:?}");
            }
        }
    }
}

fn planar_problem(rng: &mut Rng) -> Owned {
    let arms: Vec<[f64; 3]> = (0..8)
        .map(|_| {
            let a = rng.uniform(0.0, std::f64::consts::TAU);
            let m = rng.uniform(5.0, 40.0);
            [m * a.cos(), m * a.sin(), 0.0]
        })
        .collect();
    let pcsa: Vec<f64> = (0..8).map(|_| rng.uniform(200.0, 6000.0)).collect();
    let fmax: Vec<f64> = pcsa.iter().map(|a| 0.33 * a).collect();
    let mut q = [0.0; 3];
    for i in 0..8 {
        let f = 0.3 * fmax[i] * rng.uniform(0.0, 1.0);
        for k in 0..3 {
            q[k] -= arms[i][k] * f;
        }
    }
    Owned { arms, q, pcsa, fmax }
}

#[test]
fn planar_moment_arms_balance_a_moment_in_their_plane_and_report_rank_two() {
    let mut rng = Rng(5);
    for _ in 0..20 {
        let o = planar_problem(&mut rng);
        let ns = share_stress(&o.view(), QpAlgorithm::NullSpace).unwrap();
        let di = share_stress(&o.view(), QpAlgorithm::Direct).unwrap();
        assert_eq!((ns.moment_arm_rank, di.moment_arm_rank), (2, 2));
        assert_valid(&o.arms, o.q, &o.fmax, &ns);
        assert_valid(&o.arms, o.q, &o.fmax, &di);
        assert!(rel_diff(&ns.forces_n, &di.forces_n) < 1e-9);
    }
}

#[test]
fn moment_outside_the_plane_of_the_moment_arms_is_infeasible() {
    let mut rng = Rng(6);
    let mut o = planar_problem(&mut rng);
    o.q[2] = 500.0;
    for alg in [QpAlgorithm::NullSpace, QpAlgorithm::Direct] {
        match share_stress(&o.view(), alg) {
            Err(SharingError::Infeasible { unbalanced_moment_nmm: u, .. }) => {
                assert!((u[2] - 500.0).abs() < 1e-6 && u[0].abs() < 1e-3 && u[1].abs() < 1e-3, "{u:?}");
            }
            other => panic!("{alg:?}: expected Infeasible, got {other:?}"),
        }
    }
}

#[test]
fn zero_external_moment_needs_no_force() {
    let mut rng = Rng(8);
    let mut o = random_problem(&mut rng, 10, 0.5);
    o.q = [0.0; 3];
    for alg in [QpAlgorithm::NullSpace, QpAlgorithm::Direct] {
        let s = share_stress(&o.view(), alg).unwrap();
        assert!(s.forces_n.iter().all(|&f| f == 0.0), "{:?}", s.forces_n);
        assert_eq!(s.moment_residual_nmm, 0.0);
    }
}

#[test]
fn units_with_zero_max_force_carry_no_force() {
    let mut rng = Rng(9);
    let mut o = random_problem(&mut rng, 10, 0.3);
    o.fmax[2] = 0.0;
    o.fmax[7] = 0.0;
    o.q = o.q.map(|c| 0.5 * c);
    let ns = share_stress(&o.view(), QpAlgorithm::NullSpace).unwrap();
    let di = share_stress(&o.view(), QpAlgorithm::Direct).unwrap();
    for s in [&ns, &di] {
        assert_eq!((s.forces_n[2], s.forces_n[7]), (0.0, 0.0));
        assert!(s.active_lower[2] && s.active_lower[7]);
        assert_valid(&o.arms, o.q, &o.fmax, s);
    }
    assert!(rel_diff(&ns.forces_n, &di.forces_n) < 1e-10);
    // all units without force: only q = 0 is feasible
    o.fmax = vec![0.0; 10];
    assert!(matches!(share_stress(&o.view(), QpAlgorithm::NullSpace), Err(SharingError::Infeasible { .. })));
}

#[test]
fn bad_input_is_rejected_with_a_message() {
    let mut rng = Rng(10);
    let o = random_problem(&mut rng, 4, 0.5);
    let short = vec![100.0; 3];
    let p = SharingProblem { max_force_n: &short, ..o.view() };
    assert!(matches!(share_stress(&p, QpAlgorithm::NullSpace), Err(SharingError::BadInput { .. })));
    let neg = vec![-1.0, 100.0, 100.0, 100.0];
    let p = SharingProblem { pcsa_mm2: &neg, ..o.view() };
    let e = share_stress(&p, QpAlgorithm::Direct).unwrap_err();
    assert!(e.to_string().contains("pcsa_mm2[0]"), "{e}");
    let p = SharingProblem { max_force_n: &neg, ..o.view() };
    assert!(matches!(share_stress(&p, QpAlgorithm::Direct), Err(SharingError::BadInput { .. })));
    let mut arms = o.arms.clone();
    arms[1][2] = f64::NAN;
    let p = SharingProblem { moment_arms_mm: &arms, ..o.view() };
    assert!(matches!(share_stress(&p, QpAlgorithm::NullSpace), Err(SharingError::BadInput { .. })));

    let targets = vec![Some(1.2), None, None, None];
    let e = EmgProblem {
        moment_arms_mm: &o.arms,
        external_moment_nmm: o.q,
        pcsa_mm2: &o.pcsa,
        force_at_full_activation_n: &o.fmax,
        target_activation: &targets,
        untracked: UntrackedTreatment::default(),
        stability: None,
        shear_penalty: None,
        min_activation: &[],
        target_bounds_factor: None,
    };
    assert!(matches!(share_emg(&e, QpAlgorithm::NullSpace), Err(SharingError::BadInput { .. })));
    let targets = vec![None; 4];
    let e = EmgProblem {
        target_activation: &targets,
        untracked: UntrackedTreatment::StressCriterion { reference_stress_mpa: 0.0 },
        ..e
    };
    assert!(matches!(share_emg(&e, QpAlgorithm::NullSpace), Err(SharingError::BadInput { .. })));
}

fn emg_problem<'a>(o: &'a Owned, targets: &'a [Option<f64>], untracked: UntrackedTreatment) -> EmgProblem<'a> {
    EmgProblem {
        moment_arms_mm: &o.arms,
        external_moment_nmm: o.q,
        pcsa_mm2: &o.pcsa,
        force_at_full_activation_n: &o.fmax,
        target_activation: targets,
        untracked,
        stability: None,
        shear_penalty: None,
        min_activation: &[],
        target_bounds_factor: None,
    }
}

#[test]
fn emg_fed_with_the_stress_activations_returns_the_stress_solution() {
    let mut rng = Rng(21);
    let (mut worst, mut worst_raw) = (0.0f64, 0.0f64);
    let raw = SolveOptions { polish: false };
    for k in 0..100 {
        let o = random_problem(&mut rng, 10, [0.3, 0.9][k % 2]);
        let stress = share_stress(&o.view(), QpAlgorithm::NullSpace).unwrap();
        let targets: Vec<Option<f64>> = stress.activations.iter().map(|&a| Some(a)).collect();
        for alg in [QpAlgorithm::NullSpace, QpAlgorithm::Direct] {
            let p = emg_problem(&o, &targets, UntrackedTreatment::default());
            let emg = share_emg(&p, alg).unwrap();
            assert!(emg.emg_driven.iter().all(|&b| b));
            assert_valid(&o.arms, o.q, &o.fmax, &emg);
            worst = worst.max(rel_diff(&emg.forces_n, &stress.forces_n));
            let emg_raw = share_emg_with(&p, alg, &raw).unwrap();
            worst_raw = worst_raw.max(rel_diff(&emg_raw.forces_n, &stress.forces_n));
        }
    }
    // The construction is degenerate (at a = ā every multiplier is zero, so no bound is strictly active):
    // the interior point alone converges like √μ here, and the polish makes the answer exact.
    println!("EMG fed with the stress activations: max relative difference {worst_raw:.2e} without polish, {worst:.2e} with");
    assert!(worst < 1e-9, "{worst:e}");
    assert!(worst_raw < 1e-5, "{worst_raw:e}");
}

#[test]
fn emg_without_targets_reduces_to_the_stress_criterion() {
    // w (Fᵢaᵢ/PCSAᵢ)² = w (fᵢ/PCSAᵢ)²: the same minimiser as the stress criterion with f_max = F
    let mut rng = Rng(22);
    for k in 0..50 {
        let o = random_problem(&mut rng, 10, [0.3, 0.9][k % 2]);
        let stress = share_stress(&o.view(), QpAlgorithm::NullSpace).unwrap();
        let targets = vec![None; 10];
        let emg = share_emg(&emg_problem(&o, &targets, UntrackedTreatment::default()), QpAlgorithm::NullSpace).unwrap();
        assert!(emg.emg_driven.iter().all(|&b| !b));
        assert!(rel_diff(&emg.forces_n, &stress.forces_n) < 1e-9);
    }
}

/// EMG objective Σ_tracked (aᵢ − āᵢ)² + Σ_untracked (Fᵢaᵢ/(PCSAᵢσ))² (Excluded units have a = 0).
fn emg_objective(o: &Owned, targets: &[Option<f64>], sigma: f64, a: &[f64]) -> f64 {
    (0..o.n())
        .map(|i| match targets[i] {
            Some(t) => (a[i] - t).powi(2),
            None => (o.fmax[i] * a[i] / (o.pcsa[i] * sigma)).powi(2),
        })
        .sum()
}

#[test]
fn emg_with_partial_tracking_satisfies_equilibrium_and_bounds_and_beats_the_stress_answer() {
    let mut rng = Rng(23);
    let mut excluded_ok = 0;
    for k in 0..100 {
        let o = random_problem(&mut rng, 10, [0.2, 0.5][k % 2]);
        let targets: Vec<Option<f64>> =
            (0..10).map(|i| if i % 2 == 0 { Some(rng.uniform(0.0, 0.6)) } else { None }).collect();
        let sigma = DEFAULT_REFERENCE_STRESS_MPA;
        // StressCriterion for the others
        let p = emg_problem(&o, &targets, UntrackedTreatment::default());
        let ns = share_emg(&p, QpAlgorithm::NullSpace).unwrap();
        let di = share_emg(&p, QpAlgorithm::Direct).unwrap();
        for s in [&ns, &di] {
            assert_valid(&o.arms, o.q, &o.fmax, s);
            assert!(s.activations.iter().all(|&a| (0.0..=1.0).contains(&a)));
            assert_eq!(s.emg_driven, targets.iter().map(|t| t.is_some()).collect::<Vec<_>>());
        }
        assert!(rel_diff(&ns.forces_n, &di.forces_n) < 1e-9, "problem {k}");
        // optimality against a feasible competitor: the stress solution's activations
        let stress = share_stress(&o.view(), QpAlgorithm::NullSpace).unwrap();
        let j_emg = emg_objective(&o, &targets, sigma, &ns.activations);
        let j_stress = emg_objective(&o, &targets, sigma, &stress.activations);
        assert!(j_emg <= j_stress * (1.0 + 1e-12), "problem {k}: {j_emg} > {j_stress}");
        // Excluded: untracked units switched off (may be infeasible with only half the muscles)
        let p = emg_problem(&o, &targets, UntrackedTreatment::Excluded);
        match share_emg(&p, QpAlgorithm::NullSpace) {
            Ok(s) => {
                assert_valid(&o.arms, o.q, &o.fmax, &s);
                for i in (1..10).step_by(2) {
                    assert_eq!(s.forces_n[i], 0.0);
                    assert!(s.active_lower[i]);
                }
                excluded_ok += 1;
            }
            Err(SharingError::Infeasible { .. }) => {}
            Err(e) => panic!("problem {k}: {e}"),
        }
    }
    assert!(excluded_ok > 10, "only {excluded_ok} feasible problems with excluded units");
}

/// Central differences of the full solve along one direction; None when the active set changes.
fn central_difference(
    solve: impl Fn(f64) -> SharingSolution,
    base: &SharingSolution,
    eps: f64,
) -> Option<Vec<f64>> {
    let plus = solve(eps);
    let minus = solve(-eps);
    for s in [&plus, &minus] {
        if s.active_lower != base.active_lower || s.active_upper != base.active_upper {
            return None;
        }
    }
    Some(plus.forces_n.iter().zip(&minus.forces_n).map(|(p, m)| (p - m) / (2.0 * eps)).collect())
}

// Step: the data move by ε·direction with ε = 1e-3 and direction entries up to 1 mm (moment arms of
// 5–40 mm), 2 % of |q| and 5 % of f_max: relative data changes of 2e-5 to 2e-4. The central difference
// then has a truncation error ~ (2e-4)² ≈ 4e-8 relative (observed ≤ 2e-7) and, since the polished
// solves are exact to ~1e-15, a rounding error ~ 1e-15/2e-5 ≈ 5e-11. Both are far below the 1e-5
// tolerance, and at this step no active set changed between −ε, 0 and +ε on these problems.
const FD_STEP: f64 = 1e-3;

/// A random direction in the data of a problem: moment arms by up to 1 mm, q by up to 2 % of |q|,
/// f_max by up to 5 % (the sizes `FD_STEP` is chosen for).
struct DataDirection {
    arms: Vec<[f64; 3]>,
    q: [f64; 3],
    fmax: Vec<f64>,
}

fn random_direction(rng: &mut Rng, o: &Owned) -> DataDirection {
    let n = o.fmax.len();
    let arms: Vec<[f64; 3]> = (0..n).map(|_| [rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0)]).collect();
    let qn = norm3(o.q);
    let q = [0, 1, 2].map(|_| 0.02 * qn * rng.uniform(-1.0, 1.0));
    let fmax: Vec<f64> = o.fmax.iter().map(|f| 0.05 * f * rng.uniform(-1.0, 1.0)).collect();
    DataDirection { arms, q, fmax }
}

/// The problem moved by e along `d`.
fn moved(o: &Owned, e: f64, d: &DataDirection) -> Owned {
    let mut p = o.clone();
    for i in 0..p.fmax.len() {
        for c in 0..3 {
            p.arms[i][c] += e * d.arms[i][c];
        }
        p.fmax[i] += e * d.fmax[i];
    }
    for c in 0..3 {
        p.q[c] += e * d.q[c];
    }
    p
}

/// Sensitivities checked against central differences: the worst relative error, how many
/// problems were compared and how many skipped (active set changed within the step).
#[derive(Default)]
struct FdTally {
    worst: f64,
    tested: usize,
    skipped: usize,
}

impl FdTally {
    fn check(&mut self, k: usize, df: &[f64], fd: Option<Vec<f64>>) {
        match fd {
            Some(fd) => {
                let err = rel_diff(df, &fd);
                assert!(err < 1e-5, "problem {k}: sensitivity off by {err:e}\n df {df:?}\n fd {fd:?}");
                self.worst = self.worst.max(err);
                self.tested += 1;
            }
            None => self.skipped += 1,
        }
    }
}

#[test]
fn stress_sensitivity_matches_central_differences() {
    let mut rng = Rng(31);
    let mut tally = FdTally::default();
    for k in 0..150 {
        let o = random_problem(&mut rng, 10, [0.3, 0.6, 0.9][k % 3]);
        let d = random_direction(&mut rng, &o);
        let base = share_stress(&o.view(), QpAlgorithm::NullSpace).unwrap();
        let df = stress_sensitivity(&o.view(), &base, &d.arms, d.q, &d.fmax, &[], [0.0; 3]).unwrap();
        let perturbed = |e: f64| share_stress(&moved(&o, e, &d).view(), QpAlgorithm::NullSpace).unwrap();
        tally.check(k, &df, central_difference(perturbed, &base, FD_STEP));
    }
    let FdTally { worst, tested, skipped } = tally;
    println!("stress sensitivity vs central differences: {tested} problems, max relative error {worst:.2e} ({skipped} skipped: active set changed)");
    assert!(tested >= 120);
}

#[test]
fn emg_sensitivity_matches_central_differences() {
    let mut rng = Rng(32);
    let mut tally = FdTally::default();
    for k in 0..150 {
        let o = random_problem(&mut rng, 10, [0.2, 0.5][k % 2]);
        let targets: Vec<Option<f64>> =
            (0..10).map(|i| if (i + k) % 3 != 0 { Some(rng.uniform(0.0, 0.6)) } else { None }).collect();
        let untracked = if k % 4 == 3 { UntrackedTreatment::Excluded } else { UntrackedTreatment::default() };
        let Ok(base) = share_emg(&emg_problem(&o, &targets, untracked), QpAlgorithm::NullSpace) else {
            continue;
        };
        let d = random_direction(&mut rng, &o);
        let df = emg_sensitivity(&emg_problem(&o, &targets, untracked), &base, &d.arms, d.q, &d.fmax, &[], [0.0; 3]).unwrap();
        let perturbed = |e: f64| share_emg(&emg_problem(&moved(&o, e, &d), &targets, untracked), QpAlgorithm::NullSpace).unwrap();
        tally.check(k, &df, central_difference(perturbed, &base, FD_STEP));
    }
    let FdTally { worst, tested, skipped } = tally;
    println!("EMG sensitivity vs central differences: {tested} problems, max relative error {worst:.2e} ({skipped} skipped: active set changed)");
    assert!(tested >= 80);
}

/// A bare clarabel QP of the same size (10 variables, 3 equalities, box), default settings: the
/// yardstick of CRATES.md (88 µs there), timed in the same run so that machine load cancels out.
fn bare_clarabel_qp(o: &Owned) {
    use clarabel::algebra::CscMatrix;
    use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, SupportedConeT};
    let m = o.n();
    let p = CscMatrix::new(m, m, (0..=m).collect(), (0..m).collect(), o.pcsa.iter().map(|a| 1e6 / (a * a)).collect());
    let c = vec![0.0; m];
    let (mut colptr, mut rowval, mut nzval) = (vec![0], vec![], vec![]);
    for j in 0..m {
        for k in 0..3 {
            rowval.push(k);
            nzval.push(o.arms[j][k]);
        }
        rowval.extend([3 + j, 3 + m + j]);
        nzval.extend([1.0, -1.0]);
        colptr.push(rowval.len());
    }
    let a = CscMatrix::new(3 + 2 * m, m, colptr, rowval, nzval);
    let b: Vec<f64> = o.q.iter().map(|v| -v).chain(o.fmax.iter().copied()).chain(vec![0.0; m]).collect();
    let settings = DefaultSettingsBuilder::default().verbose(false).build().unwrap();
    let mut solver =
        DefaultSolver::new(&p, &c, &a, &b, &[SupportedConeT::ZeroConeT(3), SupportedConeT::NonnegativeConeT(2 * m)], settings)
            .unwrap();
    solver.solve();
}

#[test]
fn timing_of_one_solve_per_method() {
    // Not a benchmark: rough figures for the report (cargo test --release -- --nocapture). The methods are
    // interleaved over several rounds; the fastest round (least disturbed by other load) and the median
    // round are printed.
    let mut rng = Rng(41);
    let problems: Vec<Owned> = (0..60).map(|k| random_problem(&mut rng, 10, [0.3, 0.7, 0.97][k % 3])).collect();
    let needs_qp: Vec<&Owned> = problems
        .iter()
        .filter(|o| share_stress(&o.view(), QpAlgorithm::NullSpace).unwrap().qp_iterations > 0)
        .collect();
    let targets: Vec<Option<f64>> = (0..10).map(|i| if i < 5 { Some(0.2) } else { None }).collect();
    let base: Vec<SharingSolution> =
        needs_qp.iter().map(|o| share_stress(&o.view(), QpAlgorithm::NullSpace).unwrap()).collect();
    let d_arms = vec![[0.1, 0.2, 0.3]; 10];
    let d_fmax = vec![0.0; 10];
    let methods: Vec<(&str, Box<dyn Fn(usize)>)> = vec![
        ("bare clarabel QP, default settings (yardstick)", Box::new(|k| bare_clarabel_qp(needs_qp[k]))),
        ("stress NullSpace", Box::new(|k| drop(share_stress(&needs_qp[k].view(), QpAlgorithm::NullSpace).unwrap()))),
        ("stress Direct", Box::new(|k| drop(share_stress(&needs_qp[k].view(), QpAlgorithm::Direct).unwrap()))),
        (
            "stress NullSpace, no polish (tight tolerances)",
            Box::new(|k| {
                drop(share_stress_with(&needs_qp[k].view(), QpAlgorithm::NullSpace, &SolveOptions { polish: false }).unwrap())
            }),
        ),
        (
            "stress Direct, no polish (tight tolerances)",
            Box::new(|k| {
                drop(share_stress_with(&needs_qp[k].view(), QpAlgorithm::Direct, &SolveOptions { polish: false }).unwrap())
            }),
        ),
        (
            "EMG NullSpace (5 of 10 tracked)",
            Box::new(|k| {
                drop(share_emg(&emg_problem(needs_qp[k], &targets, UntrackedTreatment::default()), QpAlgorithm::NullSpace).unwrap())
            }),
        ),
        (
            "stress sensitivity (one direction)",
            Box::new(|k| drop(stress_sensitivity(&needs_qp[k].view(), &base[k], &d_arms, [1.0, 2.0, 3.0], &d_fmax, &[], [0.0; 3]).unwrap())),
        ),
    ];
    let rounds = 9;
    let mut per_call = vec![Vec::new(); methods.len()];
    for _ in 0..rounds {
        for (m, (_, f)) in methods.iter().enumerate() {
            let start = std::time::Instant::now();
            for k in 0..needs_qp.len() {
                f(k);
            }
            per_call[m].push(start.elapsed().as_secs_f64() * 1e6 / needs_qp.len() as f64);
        }
    }
    for ((label, _), times) in methods.iter().zip(&mut per_call) {
        times.sort_by(f64::total_cmp);
        println!("timing, 10 units, {label}: {:.1} µs per call (median round {:.1} µs)", times[0], times[rounds / 2]);
    }
}

// ---------------------------------------------------------------------------------------------
// stability cone

/// A stress problem with a stability cone that the solution can meet: `random_problem`'s construction
/// with its feasible forces f_t, random unit lines of action dᵢ, a random axis n, and F_other chosen so
/// that F(f_t) = Σ f_t,i dᵢ + F_other = −s n points straight into the glenoid (s = ½ Σ f_t). The
/// unconstrained optimum usually leaves the cone when β is small.
#[derive(Clone, Debug)]
struct ConeOwned {
    o: Owned,
    lines: Vec<[f64; 3]>,
    axis: [f64; 3],
    beta_deg: f64,
    other: [f64; 3],
}

impl ConeOwned {
    fn cone(&self) -> StabilityCone<'_> {
        StabilityCone {
            axis: self.axis,
            shape: ConeShape::Circular { half_angle_deg: self.beta_deg, facets: DEFAULT_CONE_FACETS },
            lines_of_action: &self.lines,
            other_force_n: self.other,
        }
    }
    fn view(&self) -> SharingProblem<'_> {
        SharingProblem { stability: Some(self.cone()), ..self.o.view() }
    }
}

fn random_cone_problem(rng: &mut Rng, n: usize, load: f64, beta_deg: f64) -> ConeOwned {
    let arms: Vec<[f64; 3]> = (0..n).map(|_| rng.unit_vector().map(|c| c * rng.uniform(5.0, 40.0))).collect();
    let pcsa: Vec<f64> = (0..n).map(|_| rng.uniform(200.0, 6000.0)).collect();
    let fmax: Vec<f64> = pcsa.iter().map(|a| 0.33 * a * rng.uniform(0.5, 1.0)).collect();
    let e = rng.unit_vector();
    let mut q = [0.0; 3];
    let mut f_t = vec![0.0; n];
    for i in 0..n {
        let share = if dot(e, arms[i]) > 0.0 { rng.uniform(0.7, 1.0) } else { rng.uniform(0.0, 0.1) };
        f_t[i] = fmax[i] * load * share;
        for k in 0..3 {
            q[k] -= arms[i][k] * f_t[i];
        }
    }
    let lines: Vec<[f64; 3]> = (0..n).map(|_| rng.unit_vector()).collect();
    let axis = rng.unit_vector();
    let s = 0.5 * f_t.iter().sum::<f64>();
    let mut other = axis.map(|c| -s * c);
    for i in 0..n {
        for k in 0..3 {
            other[k] -= f_t[i] * lines[i][k];
        }
    }
    ConeOwned { o: Owned { arms, q, pcsa, fmax }, lines, axis, beta_deg, other }
}

/// Every facet holds to 1e-9 of the forces involved, and the circular cone holds (the polygon is inscribed).
fn assert_in_cone(c: &ConeOwned, s: &SharingSolution) {
    let cone = c.cone();
    let f = cone.joint_force_n(&s.forces_n);
    let scale = norm3(c.other) + s.forces_n.iter().sum::<f64>();
    for (k, w) in cone.facet_normals().iter().enumerate() {
        let v = dot(*w, f);
        assert!(v <= 1e-9 * scale, "facet {k}: w·F = {v:e} (scale {scale})");
    }
    let angle = cone.angle_from_axis_deg(&s.forces_n);
    assert!(angle <= c.beta_deg + 1e-7, "joint force {angle}° from the axis, cone {}°", c.beta_deg);
    assert_eq!(s.joint_force_angle_deg, Some(angle));
    assert_eq!(s.active_facets.len(), DEFAULT_CONE_FACETS);
}

#[test]
fn cone_is_respected_and_null_space_and_direct_agree() {
    let mut rng = Rng(41);
    let (mut worst_raw, mut worst_polished, mut with_facet, mut count, mut no_qp) = (0.0f64, 0.0f64, 0, 0, 0);
    let raw = SolveOptions { polish: false };
    for k in 0..200 {
        let c = random_cone_problem(&mut rng, 10, [0.3, 0.6, 0.9][k % 3], [5.0, 15.0, 30.0, 60.0][k % 4]);
        let p = c.view();
        let ns = share_stress(&p, QpAlgorithm::NullSpace).unwrap();
        let di = share_stress(&p, QpAlgorithm::Direct).unwrap();
        for s in [&ns, &di] {
            assert_valid(&c.o.arms, c.o.q, &c.o.fmax, s);
            assert_in_cone(&c, s);
            assert!(s.polished, "problem {k}: polish failed");
        }
        assert_eq!(ns.active_facets, di.active_facets, "problem {k}");
        worst_polished = worst_polished.max(rel_diff(&ns.forces_n, &di.forces_n));
        let ns_raw = share_stress_with(&p, QpAlgorithm::NullSpace, &raw).unwrap();
        let di_raw = share_stress_with(&p, QpAlgorithm::Direct, &raw).unwrap();
        worst_raw = worst_raw.max(rel_diff(&ns_raw.forces_n, &di_raw.forces_n));
        worst_raw = worst_raw.max(rel_diff(&ns_raw.forces_n, &ns.forces_n));
        with_facet += ns.active_facets.iter().any(|&b| b) as usize;
        no_qp += (ns.qp_iterations == 0) as usize;
        count += 1;
        // the cone can only cost stress
        let free = share_stress(&c.o.view(), QpAlgorithm::NullSpace).unwrap();
        let stress = |f: &[f64]| f.iter().zip(&c.o.pcsa).map(|(f, a)| (f / a) * (f / a)).sum::<f64>();
        assert!(stress(&ns.forces_n) >= stress(&free.forces_n) * (1.0 - 1e-12));
    }
    println!(
        "stress with cone, {count} random problems: NullSpace vs Direct max relative difference {worst_raw:.2e} \
         without polish (and vs polished), {worst_polished:.2e} with; {with_facet} with an active facet, \
         {no_qp} solved by the bound-free optimum"
    );
    assert!(worst_raw < 1e-6, "raw answers differ by {worst_raw:e}");
    assert!(worst_polished < 1e-10, "polished answers differ by {worst_polished:e}");
    assert!(with_facet > count / 4, "too few problems with an active facet ({with_facet})");
}

#[test]
fn returned_forces_with_a_cone_satisfy_the_kkt_conditions() {
    // Independent check from the outputs: with the active facets W_a (rows wₖᵀ[d₁..dₙ]), stationarity on
    // the free set Eᵢfᵢ = rᵢᵀλ − Σ_active νₖ wₖ·dᵢ with ν ≥ 0, sign conditions at the bounds. λ and ν from
    // least squares on the free units.
    let mut rng = Rng(43);
    let mut checked = 0;
    for k in 0..150 {
        let c = random_cone_problem(&mut rng, 12, [0.3, 0.6][k % 2], [5.0, 15.0][k % 2]);
        let s = share_stress(&c.view(), QpAlgorithm::NullSpace).unwrap();
        let w = c.cone().facet_normals();
        let act: Vec<usize> = (0..w.len()).filter(|&j| s.active_facets[j]).collect();
        let free: Vec<usize> = (0..12).filter(|&i| !s.active_lower[i] && !s.active_upper[i]).collect();
        let dim = 3 + act.len();
        if free.len() < dim + 1 || act.is_empty() {
            continue;
        }
        // column of unit i: [rᵢ; −wₖ·dᵢ]
        let col = |i: usize| -> Vec<f64> {
            let mut v = c.o.arms[i].to_vec();
            v.extend(act.iter().map(|&j| -dot(w[j], c.lines[i])));
            v
        };
        let e = |i: usize| 1.0 / (c.o.pcsa[i] * c.o.pcsa[i]);
        let mat = faer::Mat::from_fn(free.len(), dim, |r, q| col(free[r])[q]);
        let rhs = faer::Mat::from_fn(free.len(), 1, |r, _| e(free[r]) * s.forces_n[free[r]]);
        use faer::linalg::solvers::SolveLstsq;
        let sol = mat.qr().solve_lstsq(&rhs);
        let eta: Vec<f64> = (0..dim).map(|q| sol[(q, 0)]).collect();
        let stat_scale = free.iter().map(|&i| e(i) * s.forces_n[i]).fold(0.0, f64::max);
        for &i in &free {
            let mismatch = (e(i) * s.forces_n[i] - col(i).iter().zip(&eta).map(|(a, b)| a * b).sum::<f64>()).abs();
            assert!(mismatch <= 1e-8 * stat_scale, "problem {k}: stationarity off by {mismatch:e}");
        }
        let nu_scale = eta[3..].iter().fold(0.0f64, |a, &v| a.max(v.abs()));
        for &nu in &eta[3..] {
            assert!(nu >= -1e-8 * nu_scale.max(1e-300), "problem {k}: negative facet multiplier {nu:e}");
        }
        for i in 0..12 {
            let g = col(i).iter().zip(&eta).map(|(a, b)| a * b).sum::<f64>();
            if s.active_lower[i] && c.o.fmax[i] > 0.0 {
                assert!(g <= 1e-8 * stat_scale, "problem {k}: unit {i} at 0 wants to pull");
            }
            if s.active_upper[i] {
                assert!(g >= e(i) * c.o.fmax[i] - 1e-8 * stat_scale, "problem {k}: unit {i} at f_max wants less");
            }
        }
        checked += 1;
    }
    println!("KKT with cone: {checked} problems checked");
    assert!(checked >= 30, "only {checked} problems had an active facet and enough free units");
}

#[test]
fn emg_fed_with_the_stress_activations_returns_the_stress_solution_with_the_cone() {
    let mut rng = Rng(44);
    let mut with_facet = 0;
    for k in 0..60 {
        let c = random_cone_problem(&mut rng, 10, [0.3, 0.7][k % 2], 10.0);
        let stress = share_stress(&c.view(), QpAlgorithm::NullSpace).unwrap();
        with_facet += stress.active_facets.iter().any(|&b| b) as usize;
        let targets: Vec<Option<f64>> = stress.activations.iter().map(|&a| Some(a)).collect();
        let e = EmgProblem { stability: Some(c.cone()), ..emg_problem(&c.o, &targets, UntrackedTreatment::default()) };
        for alg in [QpAlgorithm::NullSpace, QpAlgorithm::Direct] {
            let emg = share_emg(&e, alg).unwrap();
            let d = rel_diff(&emg.forces_n, &stress.forces_n);
            assert!(d < 1e-9, "problem {k} {alg:?}: EMG differs from stress by {d:e}");
            assert_in_cone(&c, &emg);
        }
    }
    assert!(with_facet > 20, "{with_facet}");
}

#[test]
fn problem_made_infeasible_by_the_cone_is_reported_naming_the_cone() {
    let mut rng = Rng(45);
    // (a) the other forces pull the head straight off the glenoid, far beyond what the muscles can undo
    let mut c = random_cone_problem(&mut rng, 10, 0.5, 25.0);
    c.other = c.axis.map(|x| 1e6 * x);
    assert!(share_stress(&c.o.view(), QpAlgorithm::NullSpace).is_ok());
    for alg in [QpAlgorithm::NullSpace, QpAlgorithm::Direct] {
        match share_stress(&c.view(), alg) {
            Err(SharingError::Infeasible { message, .. }) => {
                assert!(message.contains("stability cone"), "{message}");
                println!("{alg:?}: {message}");
            }
            other => panic!("{alg:?}: expected Infeasible, got {other:?}"),
        }
    }
    // (b) nothing else acts (F = 0 meets the cone), but a 0.5° cone and the moment cannot both be met
    let mut named = 0;
    for k in 0..20 {
        let mut c = random_cone_problem(&mut rng, 10, 0.9, 0.5);
        c.other = [0.0; 3];
        assert!(share_stress(&c.o.view(), QpAlgorithm::NullSpace).is_ok());
        for alg in [QpAlgorithm::NullSpace, QpAlgorithm::Direct] {
            match share_stress(&c.view(), alg) {
                Err(SharingError::Infeasible { message, unbalanced_moment_nmm }) => {
                    assert!(message.contains("stability cone"), "problem {k}: {message}");
                    assert!(norm3(unbalanced_moment_nmm) > 0.0);
                    named += 1;
                }
                Ok(s) => assert_in_cone(&c, &s),
                Err(e) => panic!("problem {k} {alg:?}: {e}"),
            }
        }
    }
    assert!(named >= 10, "only {named} infeasible");
}

#[test]
fn bad_cone_input_is_rejected() {
    let mut rng = Rng(46);
    let c = random_cone_problem(&mut rng, 4, 0.5, 25.0);
    let bad_cases: Vec<StabilityCone> = vec![
        StabilityCone { shape: ConeShape::Circular { half_angle_deg: 0.0, facets: DEFAULT_CONE_FACETS }, ..c.cone() },
        StabilityCone { shape: ConeShape::Circular { half_angle_deg: 90.0, facets: DEFAULT_CONE_FACETS }, ..c.cone() },
        StabilityCone { shape: ConeShape::Circular { half_angle_deg: 25.0, facets: 2 }, ..c.cone() },
        StabilityCone { axis: [0.0, 0.0, 2.0], ..c.cone() },
        StabilityCone { lines_of_action: &c.lines[..3], ..c.cone() },
    ];
    for cone in bad_cases {
        let p = SharingProblem { stability: Some(cone), ..c.o.view() };
        assert!(matches!(share_stress(&p, QpAlgorithm::NullSpace), Err(SharingError::BadInput { .. })), "{cone:?}");
    }
}

#[test]
fn sensitivities_with_the_cone_match_central_differences() {
    let mut rng = Rng(47);
    let (mut worst, mut tested, mut skipped, mut with_facet) = ([0.0f64; 2], [0; 2], [0; 2], [0; 2]);
    for k in 0..200 {
        let emg = k % 2 == 1;
        let c = random_cone_problem(&mut rng, 10, [0.3, 0.6][(k / 2) % 2], [8.0, 20.0][(k / 4) % 2]);
        let n = 10;
        let targets: Vec<Option<f64>> =
            (0..n).map(|i| if (i + k) % 3 != 0 { Some(rng.uniform(0.0, 0.6)) } else { None }).collect();
        let untracked = UntrackedTreatment::default();
        let d = random_direction(&mut rng, &c.o);
        let d_lines: Vec<[f64; 3]> =
            (0..n).map(|_| [rng.uniform(-0.05, 0.05), rng.uniform(-0.05, 0.05), rng.uniform(-0.05, 0.05)]).collect();
        let on = norm3(c.other);
        let d_other = [0, 1, 2].map(|_| 0.02 * on * rng.uniform(-1.0, 1.0));
        let solve = |c: &ConeOwned| {
            if emg {
                let e = EmgProblem { stability: Some(c.cone()), ..emg_problem(&c.o, &targets, untracked) };
                share_emg(&e, QpAlgorithm::NullSpace)
            } else {
                share_stress(&c.view(), QpAlgorithm::NullSpace)
            }
        };
        let Ok(base) = solve(&c) else { continue };
        if !base.active_facets.iter().any(|&b| b) {
            continue;
        }
        let df = if emg {
            let e = EmgProblem { stability: Some(c.cone()), ..emg_problem(&c.o, &targets, untracked) };
            emg_sensitivity(&e, &base, &d.arms, d.q, &d.fmax, &d_lines, d_other).unwrap()
        } else {
            stress_sensitivity(&c.view(), &base, &d.arms, d.q, &d.fmax, &d_lines, d_other).unwrap()
        };
        let perturbed = |e: f64| {
            let mut p = c.clone();
            p.o = moved(&c.o, e, &d);
            for i in 0..n {
                for l in 0..3 {
                    p.lines[i][l] += e * d_lines[i][l];
                }
            }
            for l in 0..3 {
                p.other[l] += e * d_other[l];
            }
            solve(&p).unwrap()
        };
        let plus = perturbed(FD_STEP);
        let minus = perturbed(-FD_STEP);
        let same = |s: &SharingSolution| {
            s.active_lower == base.active_lower && s.active_upper == base.active_upper && s.active_facets == base.active_facets
        };
        let e = emg as usize;
        with_facet[e] += 1;
        if !(same(&plus) && same(&minus)) {
            skipped[e] += 1;
            continue;
        }
        let fd: Vec<f64> = plus.forces_n.iter().zip(&minus.forces_n).map(|(p, m)| (p - m) / (2.0 * FD_STEP)).collect();
        let err = rel_diff(&df, &fd);
        assert!(err < 1e-5, "problem {k} (emg {emg}): sensitivity off by {err:e}\n df {df:?}\n fd {fd:?}");
        worst[e] = worst[e].max(err);
        tested[e] += 1;
    }
    println!(
        "sensitivity with cone vs central differences: stress {} problems (max rel. error {:.2e}, {} skipped), \
         EMG {} problems (max {:.2e}, {} skipped), all with active facets",
        tested[0], worst[0], skipped[0], tested[1], worst[1], skipped[1]
    );
    assert!(tested[0] >= 30 && tested[1] >= 30, "{tested:?} of {with_facet:?}");
}

// ---------------------------------------------------------------------------------------------
// lower bounds: minimum activations and EMG bounds

/// Minimum activations of 0–8 % on the random problems (their feasible forces sit at ≥ 0·f_max, so a
/// few become infeasible; those are skipped).
fn random_min_activation(rng: &mut Rng, n: usize) -> Vec<f64> {
    (0..n).map(|_| rng.uniform(0.0, 0.08)).collect()
}

#[test]
fn stress_with_minimum_activations_satisfies_its_kkt_conditions() {
    // From the outputs alone, with lᵢ = a_min,i f_max,i: on the free set fᵢ/PCSAᵢ² = rᵢᵀλ for one λ,
    // at the lower bound fᵢ = lᵢ and Eᵢlᵢ ≥ rᵢᵀλ (the unit wants less), at the upper Eᵢuᵢ ≤ rᵢᵀλ.
    let mut rng = Rng(71);
    let (mut checked, mut with_positive_lower) = (0, 0);
    for k in 0..200 {
        let o = random_problem(&mut rng, 10, [0.4, 0.8][k % 2]);
        let a_min = random_min_activation(&mut rng, 10);
        let p = SharingProblem { min_activation: &a_min, ..o.view() };
        for alg in [QpAlgorithm::NullSpace, QpAlgorithm::Direct] {
            let s = match share_stress(&p, alg) {
                Ok(s) => s,
                Err(SharingError::Infeasible { .. }) => continue,
                Err(e) => panic!("problem {k}: {e}"),
            };
            let lower: Vec<f64> = (0..10).map(|i| a_min[i] * o.fmax[i]).collect();
            for i in 0..10 {
                assert!(s.forces_n[i] >= lower[i] * (1.0 - 1e-12) && s.forces_n[i] <= o.fmax[i], "problem {k}: unit {i}");
                if s.active_lower[i] {
                    assert!((s.forces_n[i] - lower[i]).abs() <= 1e-12 * o.fmax[i], "problem {k}: unit {i} off its lower bound");
                }
            }
            let (r, scale) = residual(&o.arms, &s.forces_n, o.q);
            assert!(norm3(r) <= 1e-7 * scale);
            let free: Vec<usize> = (0..10).filter(|&i| !s.active_lower[i] && !s.active_upper[i]).collect();
            if free.len() < 3 {
                continue;
            }
            let e = |i: usize| 1.0 / (o.pcsa[i] * o.pcsa[i]);
            let lambda = free_unit_multipliers(&o, &s.forces_n, &free);
            let stat_scale = (0..10).map(|i| e(i) * s.forces_n[i]).fold(0.0, f64::max);
            // same tolerance as the bound-free KKT test: polished solves are exact to rounding
            for &i in &free {
                let mismatch = (e(i) * s.forces_n[i] - dot(o.arms[i], lambda)).abs();
                assert!(mismatch <= 1e-8 * stat_scale, "problem {k}: stationarity off by {mismatch:e}");
            }
            for i in 0..10 {
                let rl = dot(o.arms[i], lambda);
                if s.active_lower[i] {
                    assert!(rl <= e(i) * lower[i] + 1e-8 * stat_scale, "problem {k}: unit {i} at its minimum wants more");
                    with_positive_lower += (lower[i] > 0.0) as usize;
                }
                if s.active_upper[i] {
                    assert!(rl >= e(i) * o.fmax[i] - 1e-8 * stat_scale, "problem {k}: unit {i} at f_max wants less");
                }
            }
            checked += 1;
        }
    }
    println!("stress with minimum activations: {checked} solutions checked, {with_positive_lower} units at a positive minimum");
    assert!(checked >= 150 && with_positive_lower >= 100, "{checked} checked, {with_positive_lower} at a positive minimum");
}

#[test]
fn stress_sensitivity_with_minimum_activations_matches_central_differences() {
    // The lower bound a_min f_max moves with f_max: a unit held at it has df = a_min df_max.
    let mut rng = Rng(72);
    let (mut worst, mut tested, mut with_lower) = (0.0f64, 0, 0);
    for k in 0..150 {
        let o = random_problem(&mut rng, 10, [0.3, 0.6][k % 2]);
        let a_min = random_min_activation(&mut rng, 10);
        let Ok(base) = share_stress(&SharingProblem { min_activation: &a_min, ..o.view() }, QpAlgorithm::NullSpace) else {
            continue;
        };
        let d_arms: Vec<[f64; 3]> =
            (0..10).map(|_| [rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0)]).collect();
        let qn = norm3(o.q);
        let d_q = [0, 1, 2].map(|_| 0.02 * qn * rng.uniform(-1.0, 1.0));
        let d_fmax: Vec<f64> = o.fmax.iter().map(|f| 0.05 * f * rng.uniform(-1.0, 1.0)).collect();
        let p = SharingProblem { min_activation: &a_min, ..o.view() };
        let df = stress_sensitivity(&p, &base, &d_arms, d_q, &d_fmax, &[], [0.0; 3]).unwrap();
        let perturbed = |e: f64| {
            let mut p = o.clone();
            for i in 0..10 {
                for c in 0..3 {
                    p.arms[i][c] += e * d_arms[i][c];
                }
                p.fmax[i] += e * d_fmax[i];
            }
            for c in 0..3 {
                p.q[c] += e * d_q[c];
            }
            share_stress(&SharingProblem { min_activation: &a_min, ..p.view() }, QpAlgorithm::NullSpace).unwrap()
        };
        // FD_STEP and the 1e-5 tolerance as in the sensitivity tests above (their error analysis holds:
        // the bounds are linear in f_max)
        if let Some(fd) = central_difference(perturbed, &base, FD_STEP) {
            let err = rel_diff(&df, &fd);
            assert!(err < 1e-5, "problem {k}: sensitivity off by {err:e}\n df {df:?}\n fd {fd:?}");
            worst = worst.max(err);
            tested += 1;
            with_lower += (0..10).any(|i| base.active_lower[i] && a_min[i] > 0.0) as usize;
        }
    }
    println!("stress sensitivity with minimum activations: {tested} problems ({with_lower} with a unit at a positive minimum), max relative error {worst:.2e}");
    assert!(tested >= 100 && with_lower >= 80, "{tested} tested, {with_lower} with a positive minimum active");
}

#[test]
fn emg_bounds_and_minimum_activations_hold_and_their_sensitivity_matches_central_differences() {
    // λ_l ā ≤ a ≤ λ_u ā on tracked units and a ≥ a_min on all; the bounds are constant in the data, the
    // forces F a move with F.
    let mut rng = Rng(73);
    let factor = [0.5, 2.0];
    let (mut worst, mut tested, mut with_lower) = (0.0f64, 0, 0);
    for k in 0..150 {
        let o = random_problem(&mut rng, 10, [0.2, 0.4][k % 2]);
        let targets: Vec<Option<f64>> =
            (0..10).map(|i| if (i + k) % 3 != 0 { Some(rng.uniform(0.1, 0.45)) } else { None }).collect();
        let a_min: Vec<f64> = (0..10).map(|i| if targets[i].is_none() { rng.uniform(0.0, 0.08) } else { 0.02 }).collect();
        let problem = |o: &Owned| -> Result<SharingSolution, SharingError> {
            let e = EmgProblem { min_activation: &a_min, target_bounds_factor: Some(factor), ..emg_problem(o, &targets, UntrackedTreatment::default()) };
            share_emg(&e, QpAlgorithm::NullSpace)
        };
        let Ok(base) = problem(&o) else { continue };
        for i in 0..10 {
            let a = base.activations[i];
            let (lo, hi) = match targets[i] {
                Some(t) => ((factor[0] * t).max(a_min[i]), (factor[1] * t).min(1.0)),
                None => (a_min[i], 1.0),
            };
            assert!(a >= lo * (1.0 - 1e-12) && a <= hi * (1.0 + 1e-12), "problem {k}: unit {i}: a = {a} outside [{lo}, {hi}]");
        }
        let d_arms: Vec<[f64; 3]> =
            (0..10).map(|_| [rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0)]).collect();
        let qn = norm3(o.q);
        let d_q = [0, 1, 2].map(|_| 0.02 * qn * rng.uniform(-1.0, 1.0));
        let d_full: Vec<f64> = o.fmax.iter().map(|f| 0.05 * f * rng.uniform(-1.0, 1.0)).collect();
        let e = EmgProblem { min_activation: &a_min, target_bounds_factor: Some(factor), ..emg_problem(&o, &targets, UntrackedTreatment::default()) };
        let df = emg_sensitivity(&e, &base, &d_arms, d_q, &d_full, &[], [0.0; 3]).unwrap();
        let perturbed = |eps: f64| {
            let mut p = o.clone();
            for i in 0..10 {
                for c in 0..3 {
                    p.arms[i][c] += eps * d_arms[i][c];
                }
                p.fmax[i] += eps * d_full[i];
            }
            for c in 0..3 {
                p.q[c] += eps * d_q[c];
            }
            problem(&p).unwrap()
        };
        // A step of FD_STEP/10: at FD_STEP one problem of the set (k = 68, sensitivities of ~2000 N per unit
        // of data) shows a truncation error of 1.5e-5, which drops to 1.5e-7 at FD_STEP/10 (quadratic, as
        // truncation does); the rounding error there is ~1e-15/2e-6 ≈ 5e-10. Tolerance 1e-5 as above.
        if let Some(fd) = central_difference(&perturbed, &base, FD_STEP / 10.0) {
            let err = rel_diff(&df, &fd);
            assert!(err < 1e-5, "problem {k}: sensitivity off by {err:e}\n df {df:?}\n fd {fd:?}");
            worst = worst.max(err);
            tested += 1;
            with_lower += (0..10).any(|i| base.active_lower[i] && base.activations[i] > 0.0) as usize;
        }
    }
    println!("EMG sensitivity with bounds: {tested} problems ({with_lower} with a positive lower bound active), max relative error {worst:.2e}");
    assert!(tested >= 80 && with_lower >= 50, "{tested} tested, {with_lower} with a positive lower bound active");
}

#[test]
fn contradicting_activation_bounds_are_an_error_naming_the_unit() {
    let o = random_problem(&mut Rng(74), 4, 0.3);
    let targets = vec![Some(0.05), None, None, None];
    // a_min = 0.2 above λ_u ā = 2 · 0.05
    let a_min = vec![0.2, 0.0, 0.0, 0.0];
    let e = EmgProblem { min_activation: &a_min, target_bounds_factor: Some([0.5, 2.0]), ..emg_problem(&o, &targets, UntrackedTreatment::default()) };
    match share_emg(&e, QpAlgorithm::NullSpace) {
        Err(SharingError::BadInput { message }) => assert!(message.contains("unit 0"), "{message}"),
        other => panic!("expected a bad-input error, got {other:?}"),
    }
    let bad = vec![1.0, 0.0, 0.0, 0.0];
    let p = SharingProblem { min_activation: &bad, ..o.view() };
    assert!(matches!(share_stress(&p, QpAlgorithm::NullSpace), Err(SharingError::BadInput { .. })));
}

// ---------------------------------------------------------------------------------------------
// the implant's rim limit

#[test]
fn rim_limit_admits_a_force_just_inside_the_rim_and_refuses_one_just_outside() {
    // Glenoid axes (n = z): the limit is the cone over the rim seen from the centre of curvature.
    for (si, ap) in [(30.0, 30.0), (36.0, 26.0)] {
        let rim = ImplantRim { glenoid_radius_mm: 30.0, rim_si_mm: si, rim_ap_mm: ap };
        let edges = rim.cone_edges(0.0, DEFAULT_CONE_FACETS);
        let lines = [[0.0, 0.0, -1.0]];
        // a force F = f·d₀ + F_other, all in F_other: f = 0
        let force_at = |azimuth: f64, polar: f64| -> [f64; 3] {
            let (st, ct) = polar.sin_cos();
            [100.0 * st * azimuth.cos(), 100.0 * st * azimuth.sin(), -100.0 * ct]
        };
        let worst_facet = |f: [f64; 3]| {
            let cone = StabilityCone { axis: [0.0, 0.0, 1.0], shape: ConeShape::Polygon { edges: &edges }, lines_of_action: &lines, other_force_n: f };
            cone.check(1).unwrap();
            cone.facet_normals().iter().map(|w| dot(*w, f) / 100.0).fold(f64::NEG_INFINITY, f64::max)
        };
        // at the vertex azimuths the polygon touches the rim cone: 0.01° inside passes, 0.01° outside fails
        for k in 0..DEFAULT_CONE_FACETS {
            let phi = 2.0 * std::f64::consts::PI * k as f64 / DEFAULT_CONE_FACETS as f64;
            let theta = rim.polar_angle_rad(phi);
            assert!(worst_facet(force_at(phi, theta - 1e-4)) <= 0.0, "rim {si}×{ap}, azimuth {phi}: inside refused");
            assert!(worst_facet(force_at(phi, theta + 1e-4)) > 0.0, "rim {si}×{ap}, azimuth {phi}: outside admitted");
        }
        // the rim angles along the axes: asin(a/R) anterior, asin(b/R) superior
        let (_, ant) = rim.angle_and_rim_deg(force_at(0.0, 0.1));
        let (_, sup) = rim.angle_and_rim_deg(force_at(std::f64::consts::FRAC_PI_2, 0.1));
        assert!((ant - (ap / 2.0 / 30.0f64).asin().to_degrees()).abs() < 1e-9, "{ant}");
        assert!((sup - (si / 2.0 / 30.0f64).asin().to_degrees()).abs() < 1e-9, "{sup}");
        // a margin moves the limit inward by that angle
        let inner = rim.cone_edges(3.0, DEFAULT_CONE_FACETS);
        let v = inner[0];
        let polar = (v[0] * v[0] + v[1] * v[1]).sqrt().atan2(-v[2]).to_degrees();
        assert!((polar - (rim.polar_angle_rad(0.0).to_degrees() - 3.0)).abs() < 1e-9);
    }
}

#[test]
fn stress_with_the_rim_limit_keeps_the_joint_force_inside_the_rim() {
    // The cone problems of the tests above with the default rim as the limit, axis turned onto n.
    let mut rng = Rng(75);
    // an elliptical rim of 20 × 24 mm: 19.5° superior–inferior, 23.6° antero–posterior
    let rim = ImplantRim { glenoid_radius_mm: 30.0, rim_si_mm: 20.0, rim_ap_mm: 24.0 };
    let (mut active, mut solved) = (0, 0);
    for k in 0..100 {
        let c = random_cone_problem(&mut rng, 10, [0.3, 0.6][k % 2], 25.0);
        // rim edges in a frame whose z is the problem's axis
        let n = c.axis;
        let e = if n[0].abs() < 0.9 { [1.0, 0.0, 0.0] } else { [0.0, 1.0, 0.0] };
        let t1 = {
            let x = [n[1] * e[2] - n[2] * e[1], n[2] * e[0] - n[0] * e[2], n[0] * e[1] - n[1] * e[0]];
            let l = norm3(x);
            x.map(|v| v / l)
        };
        let t2 = [n[1] * t1[2] - n[2] * t1[1], n[2] * t1[0] - n[0] * t1[2], n[0] * t1[1] - n[1] * t1[0]];
        let edges: Vec<[f64; 3]> = rim
            .cone_edges(0.0, DEFAULT_CONE_FACETS)
            .iter()
            .map(|v| [0, 1, 2].map(|l| v[0] * t1[l] + v[1] * t2[l] + v[2] * n[l]))
            .collect();
        let cone = StabilityCone { shape: ConeShape::Polygon { edges: &edges }, ..c.cone() };
        let p = SharingProblem { stability: Some(cone), ..c.o.view() };
        let Ok(s) = share_stress(&p, QpAlgorithm::NullSpace) else { continue };
        solved += 1;
        // the admitted joint force lies within the rim in its direction (the polygon is inscribed)
        let f = cone.joint_force_n(&s.forces_n);
        let (angle, allowed) = rim.angle_and_rim_deg([dot(f, t1), dot(f, t2), dot(f, n)]);
        assert!(angle <= allowed + 1e-7, "problem {k}: joint force {angle}° off the axis, rim {allowed}°");
        active += s.stability_active() as usize;
    }
    println!("rim limit on random problems: {solved} solved, {active} with the limit active");
    assert!(solved >= 50 && active >= 10, "{solved} solved, {active} active");
}

// ---------------------------------------------------------------------------------------------
// the soft criterion: a penalty on the joint force's shear

impl ConeOwned {
    fn penalty(&self, shear_area_mm2: f64) -> ShearPenalty<'_> {
        ShearPenalty { axis: self.axis, shear_area_mm2, lines_of_action: &self.lines, other_force_n: self.other }
    }
}

#[test]
fn shear_penalty_needs_the_direct_algorithm_and_lowers_the_shear_as_it_grows() {
    let mut rng = Rng(81);
    let mut lowered = 0;
    for k in 0..60 {
        let c = random_cone_problem(&mut rng, 10, 0.4, 25.0);
        let p = |area: f64| SharingProblem { shear_penalty: Some(c.penalty(area)), ..c.o.view() };
        match share_stress(&p(1000.0), QpAlgorithm::NullSpace) {
            Err(SharingError::BadInput { message }) => assert!(message.contains("direct"), "{message}"),
            other => panic!("problem {k}: the null-space algorithm must refuse the penalty, got {other:?}"),
        }
        let free = share_stress(&c.o.view(), QpAlgorithm::Direct).unwrap();
        // A_s = 1e9 mm²: the penalty is 1e-12 of a unit PCSA's cost: the free answer to 1e-6
        let far = share_stress(&p(1e9), QpAlgorithm::Direct).unwrap();
        assert!(rel_diff(&far.forces_n, &free.forces_n) < 1e-6, "problem {k}");
        let pen = c.penalty(1.0);
        let mut last = pen.shear_n(&free.forces_n);
        for area in [3000.0, 1000.0, 300.0, 100.0] {
            let s = share_stress(&p(area), QpAlgorithm::Direct).unwrap();
            assert_valid(&c.o.arms, c.o.q, &c.o.fmax, &s);
            let shear = pen.shear_n(&s.forces_n);
            // a larger price never buys more shear (to rounding of the exact polish)
            assert!(shear <= last * (1.0 + 1e-9) + 1e-9, "problem {k}: A_s {area}: shear {shear} after {last}");
            lowered += (shear < 0.99 * last) as usize;
            last = shear;
        }
    }
    assert!(lowered >= 60, "the penalty lowered the shear by more than 1 % only {lowered} times");
}

#[test]
fn stress_with_the_shear_penalty_satisfies_its_kkt_conditions() {
    // Stationarity from the outputs: Eᵢfᵢ + w Σₖ pₖᵢ (pₖᵀf − πₖ) = rᵢᵀλ on the free set (w = 1/A_s²).
    let mut rng = Rng(82);
    let mut checked = 0;
    for _ in 0..100 {
        let c = random_cone_problem(&mut rng, 10, 0.5, 25.0);
        let area = 500.0;
        let pen = c.penalty(area);
        let s = share_stress(&SharingProblem { shear_penalty: Some(pen), ..c.o.view() }, QpAlgorithm::Direct).unwrap();
        assert!(s.polished, "the polish with the penalty's auxiliary variables should converge");
        let free: Vec<usize> = (0..10).filter(|&i| !s.active_lower[i] && !s.active_upper[i]).collect();
        if free.len() < 4 {
            continue;
        }
        let (rows, rhs) = pen.rows(|_| 1.0);
        let w = 1.0 / (area * area);
        let shear: Vec<f64> = rows.iter().zip(&rhs).map(|(p, r)| p.iter().zip(&s.forces_n).map(|(a, b)| a * b).sum::<f64>() - r).collect();
        let grad = |i: usize| s.forces_n[i] / (c.o.pcsa[i] * c.o.pcsa[i]) + w * (0..2).map(|k| rows[k][i] * shear[k]).sum::<f64>();
        let mut g = [[0.0; 3]; 3];
        let mut b = [0.0; 3];
        for &i in &free {
            for a in 0..3 {
                b[a] += c.o.arms[i][a] * grad(i);
                for bb in 0..3 {
                    g[a][bb] += c.o.arms[i][a] * c.o.arms[i][bb];
                }
            }
        }
        let lambda = solve3(g, b);
        let scale = free.iter().map(|&i| grad(i).abs()).fold(0.0, f64::max);
        // same relative tolerance as the KKT tests above
        for &i in &free {
            let mismatch = (grad(i) - dot(c.o.arms[i], lambda)).abs();
            assert!(mismatch <= 1e-8 * scale, "stationarity off by {mismatch:e} (scale {scale:e})");
        }
        checked += 1;
    }
    assert!(checked >= 50, "only {checked} problems with enough free units");
}

#[test]
fn sensitivities_with_the_shear_penalty_match_central_differences() {
    // The penalty rows move with the lines of action, F_other and (EMG) F: all in the tangent.
    let mut rng = Rng(83);
    let (mut worst, mut tested) = (0.0f64, 0);
    for k in 0..120 {
        let c = random_cone_problem(&mut rng, 10, [0.3, 0.5][k % 2], 25.0);
        let emg = k % 3 == 2;
        let targets: Vec<Option<f64>> = (0..10).map(|i| if i % 2 == 0 { Some(rng.uniform(0.05, 0.4)) } else { None }).collect();
        let d_arms: Vec<[f64; 3]> = (0..10).map(|_| [0, 1, 2].map(|_| rng.uniform(-1.0, 1.0))).collect();
        let qn = norm3(c.o.q);
        let d_q = [0, 1, 2].map(|_| 0.02 * qn * rng.uniform(-1.0, 1.0));
        let d_fmax: Vec<f64> = c.o.fmax.iter().map(|f| 0.05 * f * rng.uniform(-1.0, 1.0)).collect();
        let d_lines: Vec<[f64; 3]> = (0..10).map(|_| [0, 1, 2].map(|_| 0.02 * rng.uniform(-1.0, 1.0))).collect();
        let on = norm3(c.other);
        let d_other = [0, 1, 2].map(|_| 0.02 * on * rng.uniform(-1.0, 1.0));
        let solve = |cc: &ConeOwned| -> SharingSolution {
            if emg {
                let e = EmgProblem { shear_penalty: Some(cc.penalty(300.0)), ..emg_problem(&cc.o, &targets, UntrackedTreatment::default()) };
                share_emg(&e, QpAlgorithm::Direct).unwrap()
            } else {
                share_stress(&SharingProblem { shear_penalty: Some(cc.penalty(300.0)), ..cc.o.view() }, QpAlgorithm::Direct).unwrap()
            }
        };
        let base = solve(&c);
        let df = if emg {
            let e = EmgProblem { shear_penalty: Some(c.penalty(300.0)), ..emg_problem(&c.o, &targets, UntrackedTreatment::default()) };
            emg_sensitivity(&e, &base, &d_arms, d_q, &d_fmax, &d_lines, d_other).unwrap()
        } else {
            let p = SharingProblem { shear_penalty: Some(c.penalty(300.0)), ..c.o.view() };
            stress_sensitivity(&p, &base, &d_arms, d_q, &d_fmax, &d_lines, d_other).unwrap()
        };
        let perturbed = |e: f64| {
            let mut p = c.clone();
            for i in 0..10 {
                for l in 0..3 {
                    p.o.arms[i][l] += e * d_arms[i][l];
                    p.lines[i][l] += e * d_lines[i][l];
                }
                p.o.fmax[i] += e * d_fmax[i];
            }
            for l in 0..3 {
                p.o.q[l] += e * d_q[l];
                p.other[l] += e * d_other[l];
            }
            solve(&p)
        };
        // FD_STEP/10 and the 1e-5 tolerance of the bound tests above (truncation falls as the step squared)
        if let Some(fd) = central_difference(perturbed, &base, FD_STEP / 10.0) {
            let err = rel_diff(&df, &fd);
            assert!(err < 1e-5, "problem {k} (emg {emg}): sensitivity off by {err:e}\n df {df:?}\n fd {fd:?}");
            worst = worst.max(err);
            tested += 1;
        }
    }
    println!("sensitivity with the shear penalty: {tested} problems, max relative error {worst:.2e}");
    assert!(tested >= 90, "{tested} tested");
}

#[test]
fn hertz_patch_half_angle_of_the_default_implant() {
    // R* = 24·30/6 = 120 mm, E* = 500/(1 − 0.4²) = 595.2 MPa; a = (3·1000·120/(4·595.2))^(1/3) = 5.326 mm at
    // 1000 N, asin(5.326/30) = 10.23° (hand computation, docs/MODEL.md §8.3); θ_p grows as F^(1/3)
    let p = super::HertzPatch::new(24.0, 30.0, 500.0, 0.4);
    assert!((p.effective_radius_mm - 120.0).abs() < 1e-12 && (p.effective_modulus_mpa - 500.0 / 0.84).abs() < 1e-9);
    assert!((p.half_angle_deg(1000.0) - 10.23).abs() < 0.01, "{}", p.half_angle_deg(1000.0));
    let a = |f: f64| p.half_angle_deg(f).to_radians().sin() * 30.0;
    assert!((a(8000.0) / a(1000.0) - 2.0).abs() < 1e-12);
    assert_eq!(p.half_angle_deg(0.0), 0.0);
}
