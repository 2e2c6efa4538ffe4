//! Problems with exact answers: the motor step response (eq. 12), free flight, the motor-off
//! creep, exact rest, the drop, mirror symmetry, and agreement of the integrators.

use ciliahop_core::contact::printed;
use ciliahop_core::events::EventKind;
use ciliahop_core::model::{cilia, idx, motor};
use ciliahop_core::params::{Cilium, InitialHeight, Method, Params};
use ciliahop_core::record::Figure;
use ciliahop_core::record::Recording;
use ciliahop_core::system::Model;
use ciliahop_core::{simulate, simulate_batch, Observer, RunOptions};

mod common;
use common::{col, mirrored, run};

/// The robot 1 m above the surface: no cilium can touch within the run.
fn free_flight() -> Params {
    let mut p = Params::paper();
    p.body.z0 = InitialHeight::Fixed(1.0);
    p
}

#[test]
fn motor_speed_follows_eq12_over_a_whole_run() {
    let p = Params::paper();
    let r = run(&p, 5.0, 1000.0);
    let mut worst: f64 = 0.0;
    for (t, w) in r.recording.t_s.iter().zip(col(&r, "motor_speed_rad_s")).skip(1) {
        let (exact, _) = motor::step_response(&p.motor, 3.0, *t);
        worst = worst.max((w - exact).abs() / exact);
    }
    assert!(worst <= 1e-8, "relative error of ω {worst:e}");
    // The torque column is eq. 12's τ too.
    let (_, tau) = motor::step_response(&p.motor, 3.0, 0.01);
    let k = 10;
    assert!((r.recording.motor_torque_n_m[k] - tau).abs() <= 1e-8 * tau);
}

#[test]
fn free_flight_conserves_angular_momentum_and_follows_the_quadrature() {
    let mut p = free_flight();
    p.solver.rtol = 1e-11;
    p.solver.atol = 1e-14;
    let duration = 1.0;
    let r = run(&p, duration, 100.0);
    let m = &p.motor;
    // J θ̇ + J_M ω = 0: a linear invariant, kept by any Runge–Kutta method to round-off.
    let momentum_scale = m.rotor_inertia_kg_m2 * 885.0;
    let drift = col(&r, "theta_dot_rad_s")
        .iter()
        .zip(col(&r, "motor_speed_rad_s"))
        .map(|(td, w)| (p.body.inertia_kg_m2 * td + m.rotor_inertia_kg_m2 * w).abs() / momentum_scale)
        .fold(0.0, f64::max);
    assert!(drift <= 1e-13, "relative drift of the angular momentum {drift:e}");
    // ω, Ω and θ in closed form; X and Z by Gauss–Legendre quadrature of
    // X(t) = X0 + ∫ (t − s) a(s) ds with a = F_m/M (eq. 8) and gravity.
    let tau = motor::time_constant_s(m);
    let w_inf = m.supply_voltage_v / m.back_emf_v_s_rad;
    let accel = |s: f64| {
        let w = w_inf * -(-s / tau).exp_m1();
        let big_omega = w_inf * (s + tau * (-s / tau).exp_m1());
        let theta = -m.rotor_inertia_kg_m2 / p.body.inertia_kg_m2 * big_omega;
        let f = m.eccentric_mass_kg * m.eccentric_radius_m * w * w / p.body.mass_kg;
        (f * (big_omega + theta).cos(), f * (big_omega + theta).sin() - p.gravity_m_s2)
    };
    let nodes = [
        (-0.9602898564975363, 0.1012285362903763),
        (-0.7966664774136267, 0.2223810344533745),
        (-0.525532409916329, 0.3137066458778873),
        (-0.1834346424956498, 0.362683783378362),
        (0.1834346424956498, 0.362683783378362),
        (0.525532409916329, 0.3137066458778873),
        (0.7966664774136267, 0.2223810344533745),
        (0.9602898564975363, 0.1012285362903763),
    ];
    let sub = 20_000; // intervals per second: 35 per vibration period
    let h = 1.0 / sub as f64;
    let (mut ax0, mut ax1, mut az0, mut az1) = (0.0, 0.0, 0.0, 0.0);
    let mut worst: f64 = 0.0;
    let z0 = 1.0;
    for k in 0..(duration * sub as f64) as usize {
        let mid = (k as f64 + 0.5) * h;
        for &(x, w) in &nodes {
            let s = mid + 0.5 * h * x;
            let (a_x, a_z) = accel(s);
            ax0 += 0.5 * h * w * a_x;
            ax1 += 0.5 * h * w * s * a_x;
            az0 += 0.5 * h * w * a_z;
            az1 += 0.5 * h * w * s * a_z;
        }
        if (k + 1) % (sub / 100) == 0 {
            let t = (k + 1) as f64 * h;
            let sample = (t * 100.0).round() as usize;
            let x = p.body.x0_m + t * ax0 - ax1;
            let z = z0 + t * az0 - az1;
            worst = worst.max((col(&r, "x_m")[sample] - x).abs()).max((col(&r, "z_m")[sample] - z).abs());
        }
    }
    assert!(worst < 2e-12, "position error {worst:e} m");
}

#[test]
fn motor_energy_balance_in_free_flight() {
    // V I = R I² + ω J_M ω̇: the energy drawn is the copper loss plus the rotor's kinetic energy.
    let p = free_flight();
    let r = run(&p, 1.0, 10.0);
    let last = r.recording.len() - 1;
    let w = col(&r, "motor_speed_rad_s")[last];
    let drawn = col(&r, "energy_drawn_j")[last];
    let lost = col(&r, "energy_dissipated_j")[last];
    let kinetic = 0.5 * p.motor.rotor_inertia_kg_m2 * w * w;
    assert!((drawn - lost - kinetic).abs() <= 1e-9 * drawn, "{drawn} vs {lost} + {kinetic}");
}

#[test]
fn motor_off_creep_is_uniformly_accelerated() {
    let mut p = Params::paper();
    p.motor.supply_voltage_v = 0.0;
    let z0 = printed::equilibrium_height_m(&p).unwrap();
    // The closed form of docs/model.md: a = (Σ F_ix − μ+ Σ F_iz) / M from the static forces.
    let pose = cilia::Pose {
        x_m: 0.0,
        z_m: z0,
        sin_theta: 0.0,
        cos_theta: 1.0,
        vx_m_s: 0.0,
        vz_m_s: 0.0,
        theta_dot_rad_s: 0.0,
    };
    let (mut fx, mut fz) = (0.0, 0.0);
    for c in &p.cilia {
        let tip = cilia::tip(c, &pose);
        let f = cilia::contact_force(c, &pose, &tip);
        fx += f.fx_n;
        fz += f.fz_n;
    }
    let a = (fx - p.cilia[0].mu_forward * fz) / p.body.mass_kg;
    assert!((a - 1.115e-4).abs() < 1e-3 * 1.115e-4, "a = {a:e}");
    let r = run(&p, 2.0, 10.0);
    for (t, x) in r.recording.t_s.iter().zip(col(&r, "x_m")).skip(1) {
        let creep = x - p.body.x0_m;
        let exact = 0.5 * a * t * t;
        assert!((creep - exact).abs() <= 1e-3 * exact, "t = {t}: {creep:e} vs {exact:e}");
    }
    assert_eq!(r.stats.event_counts.get(EventKind::Stick), 0);
}

#[test]
fn exact_rest_with_motor_off_no_gravity_and_cilia_touching() {
    let mut p = Params::paper();
    p.motor.supply_voltage_v = 0.0;
    p.gravity_m_s2 = 0.0;
    let r = run(&p, 1.0, 100.0);
    let y0 = ciliahop_core::contact::start::initial_state(&p, &mut Model::new(&p).law).unwrap().0;
    assert_eq!(r.y_end, y0, "the robot moved");
    assert!(r.recording.contacts.iter().all(|&c| c == 8));
}

#[test]
fn drop_contact_time_matches_free_fall() {
    let mut p = Params::paper();
    p.motor.supply_voltage_v = 0.0;
    let mut touching = p.clone();
    touching.gravity_m_s2 = 0.0;
    let drop_m = 1e-3;
    p.body.z0 = InitialHeight::Fixed(printed::equilibrium_height_m(&touching).unwrap() + drop_m);
    let r = run(&p, 2.5, 100.0);
    let first = r.event_log.iter().find(|e| e.kind == EventKind::Contact).expect("no contact");
    let exact = (2.0 * drop_m / p.gravity_m_s2).sqrt();
    assert!((first.t_s - exact).abs() <= 2e-12, "contact at {} s, free fall {} s", first.t_s, exact);
}

#[test]
fn mirrored_robot_follows_the_mirrored_trajectory() {
    let p = Params::paper();
    let a = run(&p, 3.0, 1000.0);
    let b = run(&mirrored(&p), 3.0, 1000.0);
    assert!(a.stats.events > 20, "the run should switch contacts");
    // (column, sign, offset, tolerance): round-off grown over thousands of steps.
    let pairs: [(&str, f64, f64, f64); 5] = [
        ("x_m", -1.0, 0.0, 1e-11),
        ("z_m", 1.0, 0.0, 1e-11),
        ("theta_rad", -1.0, 0.0, 1e-10),
        ("motor_angle_rad", -1.0, std::f64::consts::PI, 1e-9),
        ("motor_speed_rad_s", -1.0, 0.0, 1e-9),
    ];
    for (name, sign, offset, tolerance) in pairs {
        let worst =
            col(&a, name).iter().zip(col(&b, name)).map(|(u, v)| (offset + sign * u - v).abs()).fold(0.0, f64::max);
        assert!(worst < tolerance, "{name}: mismatch {worst:e}");
    }
    assert_eq!(a.stats.events, b.stats.events);
}

#[test]
fn rk4_at_a_small_step_agrees_with_the_adaptive_methods() {
    let p = Params::paper();
    let adaptive = run(&p, 1.0, 100.0);
    let mut q = p.clone();
    q.solver.method = Method::Rk4;
    q.solver.fixed_step_s = 2e-6;
    let fixed = run(&q, 1.0, 100.0);
    let mut d = p.clone();
    d.solver.method = Method::Dopri5;
    let dopri = run(&d, 1.0, 100.0);
    for other in [&fixed, &dopri] {
        for name in ["x_m", "z_m"] {
            let worst =
                col(&adaptive, name).iter().zip(col(other, name)).map(|(u, v)| (u - v).abs()).fold(0.0, f64::max);
            assert!(worst < 1e-7, "{name}: {worst:e} m");
        }
    }
}

#[test]
fn rk4_converges_at_fourth_order_on_the_model_in_free_flight() {
    let mut reference = free_flight();
    reference.solver.rtol = 1e-12;
    reference.solver.atol = 1e-15;
    let exact = run(&reference, 0.2, 10.0);
    let x_exact = *col(&exact, "x_m").last().unwrap();
    let errors: Vec<f64> = [4e-4, 2e-4, 1e-4]
        .iter()
        .map(|&h| {
            let mut p = free_flight();
            p.solver.method = Method::Rk4;
            p.solver.fixed_step_s = h;
            (col(&run(&p, 0.2, 10.0), "x_m").last().unwrap() - x_exact).abs()
        })
        .collect();
    for w in errors.windows(2) {
        let order = (w[0] / w[1]).log2();
        assert!((order - 4.0).abs() < 0.3, "observed order {order} from {errors:?}");
    }
}

/// Recordings equal to the last bit (NaN anchors compare equal; each f64's shortest
/// round-trip form is unique).
fn same(a: &ciliahop_core::record::Recording, b: &ciliahop_core::record::Recording) -> bool {
    format!("{a:?}") == format!("{b:?}")
}

#[test]
fn identical_runs_are_bitwise_identical_and_batches_equal_single_runs() {
    for p in [Params::paper(), Params::table1()] {
        let mut q = p.clone();
        q.cilia = p.cilia.iter().map(|c| c.with_angle_deg(60.0)).collect();
        let options = RunOptions { record_forces: true, ..RunOptions::new(0.5, 1000.0) };
        let a = simulate(&p, &options, &mut |_| true);
        let b = simulate(&p, &options, &mut |_| true);
        assert!(same(&a.recording, &b.recording));
        assert_eq!(a.stats, b.stats);
        let batch = simulate_batch(&[p.clone(), q.clone(), p.clone()], &options);
        let single_q = simulate(&q, &options, &mut |_| true);
        assert!(same(&batch[0].recording, &a.recording));
        assert!(same(&batch[1].recording, &single_q.recording));
        assert!(same(&batch[2].recording, &a.recording));
        assert!(!same(&batch[0].recording, &batch[1].recording));
    }
}

#[test]
fn equilibrium_height_carries_the_weight_to_the_last_bit() {
    let p = Params::paper();
    let z = printed::equilibrium_height_m(&p).unwrap();
    let weight = p.body.mass_kg * p.gravity_m_s2;
    let force = printed::static_normal_force_n(&p, z, 0.0);
    // Adjacent floating-point heights bracket the weight.
    let below = printed::static_normal_force_n(&p, f64::from_bits(z.to_bits() - 1), 0.0);
    let above = printed::static_normal_force_n(&p, f64::from_bits(z.to_bits() + 1), 0.0);
    assert!((force - weight).abs() <= (below - force).abs().max((above - force).abs()));
    // docs/model.md: Z ≈ 0.035 m just touches; the weight presses in by ≈ 2.5 µm.
    assert!((z - 0.034997444682).abs() < 1e-11, "{z}");
}

#[test]
fn an_equilibrium_the_cilia_cannot_carry_is_refused() {
    let mut p = Params::paper();
    p.cilia.truncate(2);
    p.gravity_m_s2 = 1.0;
    p.cilia = p
        .cilia
        .iter()
        .map(|c| {
            Cilium::new(
                c.length_m,
                35.0,
                c.root_x_m,
                c.root_z_m,
                500.0,
                c.damping_n_s_m,
                c.rot_stiffness_n_m_rad,
                c.rot_damping_n_m_s_rad,
                0.25,
            )
        })
        .collect();
    let r = simulate(&p, &RunOptions::new(1.0, 100.0), &mut |_| true);
    let e = r.error.expect("should be refused");
    assert_eq!(e.kind(), "InvalidParameter");
    assert!(e.to_string().contains("body.z0_m") && e.to_string().contains("1.4000 N"), "{e}");
    assert!(r.recording.is_empty());
}

#[test]
fn failure_keeps_the_samples_and_names_time_and_quantity() {
    let mut p = Params::paper();
    p.solver.max_steps = 500;
    let r = simulate(&p, &RunOptions::new(5.0, 1000.0), &mut |_| true);
    let e = r.error.expect("should fail");
    assert_eq!(e.kind(), "TooManySteps");
    assert!(e.time_s() > 0.0 && e.time_s() < 5.0);
    let last = *r.recording.t_s.last().unwrap();
    assert!(last <= e.time_s() && last > e.time_s() - 0.002, "samples up to {last}, failed at {}", e.time_s());
    assert!(e.to_string().contains("max_steps"));
    let _ = idx::X;
}

/// Earth gravity keeps the robot on the ground, and cilia slanted alternately forward and back
/// (70°, 110°) cancel each other's push, so the tips stick whenever the motor's horizontal force
/// is within the friction cone and slide when it is not: several stick phases per revolution.
fn sticking_robot() -> Params {
    let mut p = Params::paper();
    p.gravity_m_s2 = 9.81;
    p.cilia =
        p.cilia.iter().enumerate().map(|(i, c)| c.with_angle_deg(if i % 2 == 0 { 70.0 } else { 110.0 })).collect();
    p
}

#[test]
fn stick_phases_neither_chatter_nor_crawl() {
    let p = sticking_robot();
    let r = simulate(&p, &RunOptions { record_forces: true, ..RunOptions::new(1.0, 20_000.0) }, &mut |_| true);
    assert!(r.error.is_none(), "{:?}", r.error);
    let revolutions = col(&r, "motor_angle_rad").last().unwrap() / std::f64::consts::TAU;
    let c = r.stats.event_counts;
    assert!(c.get(EventKind::Stick) as f64 > 2.0 * revolutions, "{c:?} over {revolutions} revolutions");
    assert!((r.stats.events as f64) < 30.0 * revolutions, "{} events over {revolutions} revolutions", r.stats.events);
    assert!(r.stats.steps < 10_000, "{} steps: the solver crawls", r.stats.steps);
    // Every friction force lies in its cone [−μ+ F_iz, μ− F_iz], stuck or sliding.
    for (i, cilium) in p.cilia.iter().enumerate() {
        for (k, (f, fz)) in r.recording.friction_force_n[i].iter().zip(&r.recording.normal_force_n[i]).enumerate() {
            let ratio = f / fz;
            assert!(
                ratio >= -cilium.mu_forward * (1.0 + 1e-12) && ratio <= cilium.mu_backward * (1.0 + 1e-12),
                "cilium {i} at t = {}: f/F = {ratio}, cone [{}, {}]",
                r.recording.t_s[k],
                -cilium.mu_forward,
                cilium.mu_backward
            );
        }
    }
    // While stuck the tips do not slip: the mean tip slip Ẋ − θ̇ b̄ is at round-off a good part of the time.
    let b_mean = -0.02 - 0.01596 * 70f64.to_radians().sin();
    let stuck = col(&r, "vx_m_s")
        .iter()
        .zip(col(&r, "theta_dot_rad_s"))
        .filter(|(vx, w)| (*vx - *w * b_mean).abs() < 1e-9)
        .count();
    assert!(stuck as f64 > 0.2 * r.recording.len() as f64, "{stuck} of {} samples stuck", r.recording.len());
}

#[test]
fn a_run_without_kept_samples_has_the_same_summary() {
    let p = Params::paper();
    let kept = simulate(&p, &RunOptions::new(3.0, 1000.0), &mut |_| true);
    let bare = simulate(&p, &RunOptions { keep_samples: false, ..RunOptions::new(3.0, 1000.0) }, &mut |_| true);
    // Figure by figure, NaN (no target: traverse_time_s) equal to NaN.
    let same = |a: Figure, b: Figure| match (a, b) {
        (Figure::Real(u), Figure::Real(v)) => u == v || (u.is_nan() && v.is_nan()),
        (u, v) => u == v,
    };
    for ((name, a), (_, b)) in kept.summary.figures().into_iter().zip(bare.summary.figures()) {
        assert!(same(a, b), "{name}: {a:?} != {b:?}");
    }
    assert_eq!(kept.stats, bare.stats);
    assert!(bare.recording.is_empty());
    // Nothing per sample or per event is kept: the event log too stays empty.
    assert!(bare.event_log.is_empty() && kept.event_log.len() as u64 >= kept.stats.events);
    assert!(kept.summary.max_hop_height_m > 1e-5, "{:?}", kept.summary);
}

/// Collects the chunks a streamed run hands out.
struct Chunks(Vec<Recording>);

impl Observer for Chunks {
    fn progress(&mut self, _t_s: f64) -> bool {
        true
    }

    fn chunk(&mut self, samples: Recording) -> bool {
        self.0.push(samples);
        true
    }
}

#[test]
fn a_streamed_run_hands_out_the_same_samples_in_chunks() {
    for p in [Params::paper(), Params::table1()] {
        let options = RunOptions { record_forces: true, ..RunOptions::new(1.0, 1000.0) };
        let whole = simulate(&p, &options, &mut |_| true);
        let mut chunks = Chunks(Vec::new());
        let streamed = simulate(&p, &RunOptions { chunk_samples: 128, ..options }, &mut chunks);
        assert_eq!(format!("{:?}", whole.summary), format!("{:?}", streamed.summary)); // NaN as NaN
        assert_eq!(whole.stats, streamed.stats);
        // Every chunk holds at least the asked number (a step may add a few), the last the rest.
        let lengths: Vec<usize> = chunks.0.iter().map(Recording::len).collect();
        assert!(lengths.len() >= 7 && lengths.iter().all(|&n| (128..128 + 16).contains(&n)), "{lengths:?}");
        assert_eq!(lengths.iter().sum::<usize>() + streamed.recording.len(), whole.recording.len());
        chunks.0.push(streamed.recording);
        let joined =
            |f: &dyn Fn(&Recording) -> &[f64]| chunks.0.iter().flat_map(|c| f(c).to_vec()).collect::<Vec<f64>>();
        assert_eq!(joined(&|r| &r.t_s), whole.recording.t_s);
        for k in 0..whole.recording.state.len() {
            assert_eq!(joined(&|r| &r.state[k]), whole.recording.state[k], "state column {k}");
        }
        assert_eq!(joined(&|r| &r.energy_created_j), whole.recording.energy_created_j);
        assert_eq!(joined(&|r| &r.normal_force_n[3]), whole.recording.normal_force_n[3]);
        // The event log is kept only when the samples stay in memory.
        assert!(streamed.event_log.is_empty());
        let counted: u64 = EventKind::ALL.iter().map(|&k| whole.stats.event_counts.get(k)).sum();
        assert_eq!(whole.event_log.len() as u64, counted);
        assert!(whole.event_log.iter().all(|e| whole.stats.event_counts.get(e.kind) > 0));
    }
}

#[test]
fn accelerations_are_the_derivatives_of_the_velocities() {
    let p = free_flight();
    let r = simulate(&p, &RunOptions { record_accelerations: true, ..RunOptions::new(0.5, 100_000.0) }, &mut |_| true);
    let (vx, ax) = (col(&r, "vx_m_s"), &r.recording.acceleration[0]);
    let dt = 1e-5;
    // Central differences of the sampled velocity: error O(dt²·x⁗) ≈ 1e-6 of the amplitude.
    let mut worst: f64 = 0.0;
    for k in 1..vx.len() - 1 {
        worst = worst.max(((vx[k + 1] - vx[k - 1]) / (2.0 * dt) - ax[k]).abs());
    }
    let amplitude = ax.iter().fold(0.0f64, |m, a| m.max(a.abs()));
    assert!(worst < 1e-4 * amplitude, "{worst:e} of {amplitude:e}");
}

#[test]
fn default_tolerances_are_within_the_documented_accuracy_over_ten_seconds() {
    // docs/numerics.md promises X, Z within 1e-6 m and θ within 1e-5 rad of a converged
    // solution; observed 2.8e-10 m (X), 2.6e-10 m (Z) and 5.5e-9 rad (θ): the bounds are about
    // ten times that, so that a loss of accuracy shows long before the promise is broken.
    let p = Params::paper();
    let mut converged = p.clone();
    converged.solver.rtol = 1e-12;
    converged.solver.atol = 1e-15;
    let (a, b) = (run(&p, 10.0, 100.0), run(&converged, 10.0, 100.0));
    for (name, tolerance) in [("x_m", 3e-9), ("z_m", 3e-9), ("theta_rad", 6e-8)] {
        let worst = col(&a, name).iter().zip(col(&b, name)).map(|(u, v)| (u - v).abs()).fold(0.0, f64::max);
        assert!(worst < tolerance, "{name}: {worst:e}");
    }
    assert!(a.summary.hop_count > 40, "{:?}", a.summary);
}
