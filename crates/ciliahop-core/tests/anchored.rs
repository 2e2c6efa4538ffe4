//! The anchored law against closed forms, conservation and symmetry (docs/model.md).

use ciliahop_core::contact::{mode_code, start};
use ciliahop_core::events::EventKind;
use ciliahop_core::model::cilia::Pose;
use ciliahop_core::model::{cilia, idx, BASE};
use ciliahop_core::params::{Cilium, DutySchedule, Eccentric, InitialHeight, Method, Params, TipFriction};
use ciliahop_core::system::Model;
use ciliahop_core::{simulate, Run, RunOptions};

mod common;
use common::{col, mirrored, run};

fn motor_off(mut p: Params) -> Params {
    p.motor.duty = DutySchedule::constant(0.0);
    p
}

/// Eqs. 8 and 11 as printed: the body carries its own weight M g alone (docs/model.md's
/// documented rests are of this drive).
fn centrifugal(mut p: Params) -> Params {
    p.motor.eccentric = Eccentric::Centrifugal;
    p
}

#[test]
fn table1_equilibrium_matches_the_documented_rest() {
    let p = centrifugal(Params::table1());
    let mut model = Model::new(&p);
    let (y, s) = start::initial_state(&p, &mut model.law).unwrap();
    // Our solve: 0.8146 mm forward, 0.3221 mm below first touch, θ = −6.69e-7 rad.
    assert!(((s.x_m - p.body.x0_m) * 1e3 - 0.8146).abs() < 1e-4, "{}", s.x_m);
    assert!(((s.touch_z_m - s.z_m) * 1e3 - 0.3221).abs() < 1e-4, "{}", s.z_m);
    assert!((s.theta_rad + 6.69e-7).abs() < 1e-9, "{}", s.theta_rad);
    // The rearmost tip sits at the forward-slip edge, its anchor moved by about 14 nm.
    assert_eq!(s.modes[..7], [mode_code::STICK; 7]);
    assert_eq!(s.modes[7], mode_code::SLIP_FORWARD);
    let pose = Pose::of_state(&y);
    let undeformed_x = s.x_m - (s.x_m - p.body.x0_m)
        + cilia::tip_x_offset(
            &p.cilia[7],
            &Pose::of_state(&{
                let mut y0 = y.clone();
                y0[idx::X] = p.body.x0_m;
                y0[idx::Z] = s.touch_z_m;
                y0[idx::THETA] = 0.0;
                y0
            }),
        );
    let moved_nm = (s.anchors_m[7] - undeformed_x) * 1e9;
    assert!((moved_nm - 14.2).abs() < 0.5, "{moved_nm} nm");
    // ψ* = 66.85° and forces balanced to round-off.
    let (mut fx, mut fz, mut torque) = (0.0, p.body.mass_kg * -p.gravity_m_s2, 0.0);
    for (i, c) in p.cilia.iter().enumerate() {
        let root = cilia::root(c, &pose);
        let shape = cilia::anchored_shape(c, &pose, &root, s.anchors_m[i], 0.0, [1.0, 0.0]);
        let psi = shape.sin_psi.atan2(shape.cos_psi).to_degrees();
        assert!((psi - 66.85).abs() < 0.01, "ψ* = {psi}");
        fx += shape.f0[0];
        fz += shape.f0[1];
        torque += (s.anchors_m[i] - s.x_m) * shape.f0[1] + s.z_m * shape.f0[0];
        if i == 7 {
            assert!((shape.f0[0] + 0.23 * shape.f0[1]).abs() < 1e-13, "{:e}", shape.f0[0] + 0.23 * shape.f0[1]);
        }
    }
    assert!(fx.abs() < 1e-12 && fz.abs() < 1e-12 && torque.abs() < 1e-12, "{fx} {fz} {torque}");
    assert!(s.residual < 1e-12);
}

#[test]
fn eq7_tip_friction_puts_the_four_rearmost_tips_at_the_edge() {
    let mut p = centrifugal(Params::table1());
    p.contact.tip_friction = TipFriction::Eq7;
    let s = start::anchored_equilibrium(&p).unwrap();
    assert_eq!(s.modes[..4], [mode_code::STICK; 4]);
    assert_eq!(s.modes[4..], [mode_code::SLIP_FORWARD; 4]);
    assert!(((s.x_m - p.body.x0_m) * 1e3 - 0.8146).abs() < 1e-4);
    assert!((s.theta_rad + 1.09e-6).abs() < 1e-8, "{}", s.theta_rad);
}

#[test]
fn the_coupled_drive_rests_lower_by_the_weight_of_the_eccentric_mass() {
    let p = Params::table1();
    let coupled = start::anchored_equilibrium(&p).unwrap();
    let printed = start::anchored_equilibrium(&centrifugal(p.clone())).unwrap();
    // The cilia carry (M + m) g instead of M g: the sink grows by about m / M (0.086 %).
    let sink = |s: &start::StartReport| s.touch_z_m - s.z_m;
    let ratio = sink(&coupled) / sink(&printed);
    assert!(ratio > 1.0 + 0.0012 / 1.4 && ratio < 1.0 + 1.5 * 0.0012 / 1.4, "{ratio}");
    assert!(((sink(&coupled) * 1e3) - 0.32245).abs() < 1e-4, "{}", sink(&coupled));
}

#[test]
fn motor_off_the_coupled_drive_with_its_mass_hanging_is_a_rest_for_ten_seconds() {
    // The eccentric mass is a pendulum on the rotor: it rests hanging below the axis.
    let mut p = motor_off(Params::table1());
    let theta = start::anchored_equilibrium(&p).unwrap().theta_rad;
    p.motor.initial_angle_rad = -std::f64::consts::FRAC_PI_2 - theta;
    let r = run(&p, 10.0, 10.0);
    let (y0, y) = (&r.start, &r.y_end);
    // To the round-off of the static solve (its residual force over the cilia's stiffness).
    assert!((y[idx::X] - y0.x_m).abs() < 2e-12, "{}", y[idx::X] - y0.x_m);
    assert!((y[idx::Z] - y0.z_m).abs() < 2e-12, "{}", y[idx::Z] - y0.z_m);
    assert!((y[idx::THETA] - y0.theta_rad).abs() < 1e-10);
    assert!(y[idx::MOTOR_SPEED].abs() < 1e-10, "{}", y[idx::MOTOR_SPEED]);
    assert!(r.summary.audit.energy_created_j.abs() < 1e-15);
    // Held level instead, it swings down: the body moves, the audit still closes.
    p.motor.initial_angle_rad = 0.0;
    let r = run(&p, 10.0, 10.0);
    assert!(r.y_end[idx::MOTOR_SPEED].abs() > 0.0);
    let a = r.summary.audit;
    assert!(a.motor_losses_j > 1e-11 && a.energy_created_j.abs() < 1e-9 * a.motor_losses_j, "{a:?}");
}

#[test]
fn motor_off_the_equilibrium_is_a_rest_for_ten_seconds() {
    let p = centrifugal(motor_off(Params::table1()));
    let r = run(&p, 10.0, 10.0);
    let y0 = &r.start;
    let y = &r.y_end;
    assert!((y[idx::X] - y0.x_m).abs() < 1e-12, "{}", y[idx::X] - y0.x_m);
    assert!((y[idx::Z] - y0.z_m).abs() < 1e-12);
    assert!((y[idx::THETA] - y0.theta_rad).abs() < 1e-10);
    for i in 0..8 {
        assert!((y[BASE + i] - y0.anchors_m[i]).abs() < 1e-12, "anchor {i}");
    }
    assert!(r.summary.audit.energy_created_j.abs() < 1e-15);
}

#[test]
fn printed_law_drift_creates_the_work_of_its_spring_x_forces() {
    // Motor off from the equilibrium height: the robot creeps at (ΣF_ix − μ+ΣF_iz)/M, and the
    // audit's residual is the work ΣF_ix·ΔX that no energy pays for.
    let p = motor_off(Params::paper());
    let r = run(&p, 20.0, 10.0);
    let z0 = r.z0_m;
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
    let mu = p.cilia[0].mu_forward;
    let a = (fx - mu * fz) / p.body.mass_kg;
    assert!((a - 1.1151e-4).abs() < 1e-7, "{a}");
    let dx = r.y_end[idx::X] - p.body.x0_m;
    assert!((dx - 0.5 * a * 400.0).abs() / dx < 1e-3, "{dx}");
    let created = r.summary.audit.energy_created_j;
    assert!((created / (fx * dx) - 1.0).abs() < 1e-3, "{created} vs {}", fx * dx);
}

#[test]
fn anchored_energy_balance_closes_and_tightens_with_the_tolerance() {
    let mut figures = vec![];
    for (rtol, atol) in [(1e-10, 1e-13), (1e-12, 1e-15)] {
        let mut p = Params::table1();
        p.solver.rtol = rtol;
        p.solver.atol = atol;
        let r = run(&p, 10.0, 100.0);
        let a = r.summary.audit;
        let budget = a.work_eccentric_j + a.dissipated_dampers_j + a.dissipated_friction_j;
        let ratio = a.energy_created_j.abs() / budget;
        println!("rtol {rtol:e}: created {:.3e} J of {budget:.3e} J ({ratio:.2e})", a.energy_created_j);
        figures.push(ratio);
        assert!(r.stats.event_counts.get(EventKind::TouchDown) > 5000);
    }
    assert!(figures[0] < 1e-6, "{figures:?}");
    assert!(figures[1] < figures[0], "{figures:?}");
}

#[test]
fn mirrored_robot_follows_the_mirrored_trajectory() {
    let p = Params::table1();
    let a = run(&p, 1.0, 500.0);
    let b = run(&mirrored(&p), 1.0, 500.0);
    for (name, sign, tol) in [("x_m", -1.0, 1e-9), ("z_m", 1.0, 1e-9), ("theta_rad", -1.0, 1e-8)] {
        let err = col(&a, name).iter().zip(col(&b, name)).map(|(u, v)| (u - sign * v).abs()).fold(0.0, f64::max);
        assert!(err < tol, "{name}: {err}");
    }
    let td = |r: &Run| r.stats.event_counts.get(EventKind::TouchDown);
    assert_eq!(td(&a), td(&b));
}

#[test]
fn rk4_converges_at_fourth_order_on_a_stuck_robot() {
    // High friction and a slow motor: every tip stays stuck, so the run has no events and the
    // anchored right-hand side is smooth.
    let mut p = centrifugal(Params::table1());
    p.cilia = p
        .cilia
        .iter()
        .map(|c| Cilium::new(c.length_m, 70.0, c.root_x_m, c.root_z_m, 2e3, 0.1, 1e-5, 1e-5, 2.0))
        .collect();
    p.motor.duty = DutySchedule::constant(0.01);
    let reference = {
        let mut q = p.clone();
        q.solver.rtol = 1e-13;
        q.solver.atol = 1e-16;
        run(&q, 0.04, 25.0)
    };
    assert_eq!(reference.stats.events, 0, "{:?} {:?}", reference.event_log, reference.start);
    let mut errors = vec![];
    for h in [8e-3, 4e-3, 2e-3] {
        let mut q = p.clone();
        q.solver.method = Method::Rk4;
        q.solver.fixed_step_s = h;
        let r = run(&q, 0.04, 25.0);
        let e =
            (r.y_end[idx::VX] - reference.y_end[idx::VX]).abs() + (r.y_end[idx::VZ] - reference.y_end[idx::VZ]).abs();
        errors.push(e);
    }
    let order = (errors[0] / errors[2]).log2() / 2.0;
    assert!((order - 4.0).abs() < 0.3, "order {order} from {errors:?}");
}

#[test]
fn numeric_start_below_the_surface_is_refused_and_touching_tips_anchor() {
    let mut p = Params::table1();
    p.body.z0 = InitialHeight::Fixed(0.0345);
    let r = simulate(&p, &RunOptions::new(0.1, 10.0), &mut |_| true);
    let e = r.error.unwrap().to_string();
    assert!(e.contains("body.z0_m") && e.contains("below the surface") && e.contains("printed"), "{e}");
    let touch = ciliahop_core::contact::printed::touch_height_m(&p);
    p.body.z0 = InitialHeight::Fixed(touch);
    let r = run(&p, 0.05, 100.0);
    assert_eq!(r.start.modes, vec![mode_code::STICK; 8]);
    p.body.z0 = InitialHeight::Fixed(touch + 1e-4);
    let r = run(&p, 0.05, 100.0);
    assert_eq!(r.start.modes, vec![mode_code::AIR; 8]);
    // Falling 0.1 mm in 5e-4 m/s² takes 0.632 s: nothing touches within 0.05 s.
    assert_eq!(r.stats.event_counts.get(EventKind::TouchDown), 0);
}

fn at_angle(angle_deg: f64) -> Params {
    let mut p = Params::table1();
    p.cilia = p.cilia.iter().map(|c| c.with_angle_deg(angle_deg)).collect();
    p
}

#[test]
fn the_rest_exists_over_the_range_of_angles_and_matches_the_documented_set_at_50_degrees() {
    for angle in [35.0, 40.0, 45.0, 50.0, 55.0, 60.0, 65.0, 70.0, 75.0, 80.0, 85.0] {
        let s = start::anchored_equilibrium(&at_angle(angle)).unwrap_or_else(|e| panic!("{angle}°: {e}"));
        assert!(s.residual < 1e-12, "{angle}°: residual {}", s.residual);
    }
    // docs/model.md: at 50°, tips 0-1 at the backward edge, 2 stuck, 3-7 forward.
    let s = start::anchored_equilibrium(&at_angle(50.0)).unwrap();
    use mode_code::*;
    assert_eq!(
        s.modes,
        vec![SLIP_BACKWARD, SLIP_BACKWARD, STICK, SLIP_FORWARD, SLIP_FORWARD, SLIP_FORWARD, SLIP_FORWARD, SLIP_FORWARD]
    );
}

#[test]
fn default_tolerances_of_the_anchored_law_are_pinned_against_a_converged_run() {
    // The default robot at its default tolerances (rtol 1e-10, atol 1e-13) under DOP853, the
    // reference method, against rtol 1e-12, atol 1e-15 over 2 s: observed 3.3e-11 m (X),
    // 4.2e-11 m (Z) and 5.8e-10 rad (θ); the bounds are about ten times that, so that a loss of
    // accuracy shows. The default method's pin is in tests/segmented.rs.
    let mut p = Params::table1();
    p.solver.method = Method::Dop853;
    let mut converged = p.clone();
    converged.solver.rtol = 1e-12;
    converged.solver.atol = 1e-15;
    let (a, b) = (run(&p, 2.0, 1000.0), run(&converged, 2.0, 1000.0));
    for (name, tolerance) in [("x_m", 3e-10), ("z_m", 4e-10), ("theta_rad", 6e-9)] {
        let worst = col(&a, name).iter().zip(col(&b, name)).map(|(u, v)| (u - v).abs()).fold(0.0, f64::max);
        assert!(worst < tolerance, "{name}: {worst:e}");
    }
    // The same touch-downs and lift-offs (2,216 and 2,224); of about 3,500 slip starts and 2,800
    // stops, one pair more in the converged run (a slip that starts and stops within the tolerance).
    let (ka, kb) = (&a.stats.event_counts, &b.stats.event_counts);
    for kind in [EventKind::TouchDown, EventKind::LiftOff, EventKind::Jam, EventKind::Unjam, EventKind::Kink] {
        assert_eq!(ka.get(kind), kb.get(kind), "{kind:?}");
    }
    assert_eq!(ka.get(EventKind::TouchDown), 2216);
    for kind in [EventKind::SlipStart, EventKind::SlipStop] {
        assert!(ka.get(kind).abs_diff(kb.get(kind)) <= 1, "{kind:?}: {ka:?} {kb:?}");
    }
    // The audit closes to 6.6e-8 of the throughput at the default tolerances, 1.7e-9 converged.
    for (r, bound) in [(&a, 2e-7), (&b, 1e-8)] {
        let s = &r.summary.audit;
        let throughput = s.work_eccentric_j + s.dissipated_dampers_j + s.dissipated_friction_j;
        assert!(s.energy_created_j.abs() < bound * throughput, "{s:?}");
    }
}
