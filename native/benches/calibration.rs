//! Calibration (issue 16 targets: each < 1 s on the 2-core machine):
//! `cargo bench -p robomach --bench calibration`.
//!
//! - `identify_1000_load_tests`: joint compliances from 1,000 load tests (three translations
//!   each, 3,000 measurements) on the GP225, measurements from a "true" robot that differs from
//!   nominal by up to a factor 2 per joint, 5 um noise.
//! - `plan_over_10000_candidates`: greedy D-optimal planning over 10,000 candidate load tests
//!   (random poses, offset TCP, forces of 500 N), until all six joints are identified with the
//!   default bounds (condition <= 30, relative std <= 5 %).
//!
//! Data come from a fixed-seed SplitMix64 generator, so every run times the same problem.

use criterion::{Criterion, SamplingMode, criterion_group, criterion_main};
use nalgebra::{Matrix3, Vector3, Vector6};
use robomach::calibration::compliance_identification::{
    IdentificationOptions, LoadTest, identify_from_load_tests, predict_load_test,
};
use robomach::calibration::experiment_design::{CandidateTest, PlanOptions, plan_load_tests};
use robomach::kinematics::Chain;
use robomach::robot::{Frame, Joints, Robot};
use std::hint::black_box;

struct Rng(u64);
impl Rng {
    fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }
    fn normal(&mut self) -> f64 {
        let u1 = 1.0 - self.uniform();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * self.uniform()).cos()
    }
}

/// A random pose, TCP and wrench inside the GP225 workspace.
fn random_test(rng: &mut Rng) -> (Joints, Frame, Vector6<f64>) {
    let lo = [-2.5, -0.5, -0.8, -2.5, 0.4, -2.5];
    let hi = [2.5, 0.9, 0.9, 2.5, 1.8, 2.5];
    let q = Joints::from_fn(|i, _| rng.range(lo[i], hi[i]) * if i == 4 && rng.uniform() < 0.5 { -1.0 } else { 1.0 });
    let tcp = Frame { r: Matrix3::identity(), p: Vector3::new(rng.range(-0.1, 0.1), rng.range(-0.1, 0.1), rng.range(0.2, 0.4)) };
    let f = Vector3::new(rng.normal(), rng.normal(), rng.normal()).normalize() * 500.0;
    (q, tcp, Vector6::new(f.x, f.y, f.z, 0.0, 0.0, 0.0))
}

fn bench(c: &mut Criterion) {
    let robot = Robot::gp225();
    let chain = Chain::new(&robot);
    let k0 = robot.stiffness();
    let c0 = k0.map(|k| 1.0 / k);
    let factors = [1.6, 0.7, 1.3, 0.55, 1.9, 1.25];
    let c_true = Joints::from_fn(|i, _| c0[i] * factors[i]);
    let mut rng = Rng(42);
    let tests: Vec<LoadTest> = (0..1000)
        .map(|k| {
            let (q, tcp, wrench) = random_test(&mut rng);
            let mut t = LoadTest::translation(q, tcp, wrench, Vector3::zeros(), 5e-6, &format!("g{}", k % 10));
            let exact = predict_load_test(&chain, &t, &c_true);
            for m in 0..3 {
                t.displacement[m] = exact[m] + 5e-6 * rng.normal();
            }
            t
        })
        .collect();
    let options = IdentificationOptions::from_stiffness(&k0);
    let candidates: Vec<CandidateTest> = (0..10_000)
        .map(|k| {
            let (q, tcp, wrench) = random_test(&mut rng);
            CandidateTest {
                q,
                tcp,
                wrench,
                sigma: Vector6::from_element(5e-6),
                measured: [true, true, true, false, false, false],
                group: format!("c{k}"),
            }
        })
        .collect();
    let plan_options = PlanOptions::from_stiffness(&k0);
    match (identify_from_load_tests(&chain, &tests, &options), plan_load_tests(&chain, &candidates, &plan_options)) {
        (Ok(fit), Ok(plan)) => println!(
            "identification: {} iterations, converged {}, condition {:.1}; plan: {} tests, {}",
            fit.iterations,
            fit.converged,
            fit.identifiability.condition_number,
            plan.tests.len(),
            plan.message
        ),
        (a, b) => panic!("{:?} / {:?}", a.err(), b.err()),
    }
    let mut g = c.benchmark_group("calibration");
    g.sampling_mode(SamplingMode::Flat).sample_size(10);
    g.bench_function("identify_1000_load_tests", |b| b.iter(|| black_box(identify_from_load_tests(&chain, &tests, &options))));
    g.bench_function("plan_over_10000_candidates", |b| b.iter(|| black_box(plan_load_tests(&chain, &candidates, &plan_options))));
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
