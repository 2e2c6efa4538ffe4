//! The coupled eccentric drive (docs/model.md): in free flight the system's momentum, angular
//! momentum and centre of mass are conserved and the kinetic energy is the electrical energy
//! drawn less the motor's losses; eq. 8 (the centrifugal force alone) breaks all three.

use ciliahop_core::model::drive::{eccentric_offset, CarrierLoad};
use ciliahop_core::model::idx;
use ciliahop_core::params::{DutySchedule, Eccentric, InitialHeight, Method, Params};
use ciliahop_core::system::Model;
use ciliahop_core::Run;

mod common;
use common::{col, mirrored, run};

/// The default robot far above the ground without gravity, its motor axis off the COM.
fn free_flight(eccentric: Eccentric) -> Params {
    let mut p = Params::table1();
    p.motor.eccentric = eccentric;
    p.gravity_m_s2 = 0.0;
    p.body.z0 = InitialHeight::Fixed(1.0);
    p.motor.force_point_x_m = 0.004;
    p.motor.force_point_z_m = -0.002;
    p.solver.rtol = 1e-12;
    p.solver.atol = 1e-15;
    p
}

/// (P, L about `origin`, the system's COM) at state y.
fn invariants(p: &Params, y: &[f64], origin: [f64; 2]) -> ([f64; 2], f64, [f64; 2]) {
    let (m, mass) = (&p.motor, p.body.mass_kg);
    let theta = y[idx::THETA];
    let carrier = CarrierLoad {
        mass_kg: mass,
        inertia_kg_m2: p.body.inertia_kg_m2,
        sin_theta: theta.sin(),
        cos_theta: theta.cos(),
        theta_dot_rad_s: y[idx::THETA_DOT],
        rotor_angle_rad: theta + y[idx::MOTOR_ANGLE],
        rotor_speed_rad_s: y[idx::THETA_DOT] + y[idx::MOTOR_SPEED],
        force_n: [0.0; 2],
        torque_n_m: 0.0,
        motor_torque_n_m: 0.0,
        gravity_m_s2: [0.0; 2],
    };
    let (offset, v_rel) = eccentric_offset(m, &carrier);
    let (g, v) = ([y[idx::X], y[idx::Z]], [y[idx::VX], y[idx::VZ]]);
    let (pe, ve) = ([g[0] + offset[0], g[1] + offset[1]], [v[0] + v_rel[0], v[1] + v_rel[1]]);
    let me = m.eccentric_mass_kg;
    let momentum = [mass * v[0] + me * ve[0], mass * v[1] + me * ve[1]];
    let cross = |a: [f64; 2], b: [f64; 2]| a[0] * b[1] - a[1] * b[0];
    let rel = |q: [f64; 2]| [q[0] - origin[0], q[1] - origin[1]];
    let j_rotor = m.rotor_inertia_kg_m2 - me * m.eccentric_radius_m.powi(2);
    let angular = mass * cross(rel(g), v)
        + p.body.inertia_kg_m2 * y[idx::THETA_DOT]
        + j_rotor * carrier.rotor_speed_rad_s
        + me * cross(rel(pe), ve);
    let total = mass + me;
    (momentum, angular, [(mass * g[0] + me * pe[0]) / total, (mass * g[1] + me * pe[1]) / total])
}

fn spin_up(p: &Params) -> Run {
    run(p, 0.5, 1000.0)
}

#[test]
fn free_flight_conserves_momentum_angular_momentum_and_the_centre_of_mass() {
    for (spinning, method) in [(false, Method::Dop853), (true, Method::Dop853), (true, Method::Segmented)] {
        let mut p = free_flight(Eccentric::Coupled);
        p.solver.method = method;
        if spinning {
            // Start from the end of a spin-up: the rotor at speed, the carrier moving.
            let first = spin_up(&p);
            p.body.vx0_m_s = first.y_end[idx::VX];
            p.body.vz0_m_s = first.y_end[idx::VZ];
        }
        let r = spin_up(&p);
        let y0: Vec<f64> = r.recording.state.iter().map(|c| c[0]).collect();
        let origin = Model::new(&p).system_com_m(&y0);
        let (p0, l0, c0) = invariants(&p, &y0, origin);
        let (p1, l1, c1) = invariants(&p, &r.y_end, origin);
        assert!((p1[0] - p0[0]).abs() < 1e-13 && (p1[1] - p0[1]).abs() < 1e-13, "P {p0:?} → {p1:?}");
        assert!((l1 - l0).abs() < 1e-15, "L {l0} → {l1}");
        let t = r.summary.duration_s;
        let drift = [c1[0] - c0[0] - p0[0] / 1.4012 * t, c1[1] - c0[1] - p0[1] / 1.4012 * t];
        assert!(drift[0].abs() < 1e-13 && drift[1].abs() < 1e-13, "COM {drift:?}");
        // The recorded COM columns are the same point.
        let com_x = col(&r, "com_x_m");
        assert!((com_x[com_x.len() - 1] - c1[0]).abs() < 1e-15);
        // The audit is the system's: kinetic energy = drawn − copper and viscous losses.
        let a = r.summary.audit;
        assert!(a.system);
        assert!(a.energy_drawn_j > 1e-2, "{a:?}");
        assert!(a.energy_created_j.abs() < 1e-13 * a.energy_drawn_j, "{a:?}");
    }
}

#[test]
fn eq8_in_the_same_free_flight_leaves_the_carrier_drifting() {
    let p = free_flight(Eccentric::Centrifugal);
    let r = spin_up(&p);
    let y0: Vec<f64> = r.recording.state.iter().map(|c| c[0]).collect();
    let (p0, _, _) = invariants(&p, &y0, [0.0, 1.0]);
    let (p1, _, _) = invariants(&p, &r.y_end, [0.0, 1.0]);
    // MODEL.md: 7.2e-4 kg·m/s from nothing; the carrier drifts at about (−0.34, +0.39) mm/s.
    let gained = (p1[0] - p0[0]).hypot(p1[1] - p0[1]);
    assert!(gained > 6e-4 && gained < 8e-4, "{gained}");
    // Backwards and upwards, as on the ground at every start.
    assert!(p1[0] < -4e-4 && p1[1] > 4e-4, "{p1:?}");
}

#[test]
fn without_an_eccentric_mass_the_motor_follows_eq12_on_a_clamped_carrier() {
    let mut p = free_flight(Eccentric::Coupled);
    p.motor.eccentric_mass_kg = 0.0;
    p.body.inertia_kg_m2 = 1e9;
    let r = run(&p, 0.2, 1000.0);
    let w = col(&r, "motor_speed_rad_s");
    for (k, &t) in r.recording.t_s.iter().enumerate() {
        let (exact, _) = ciliahop_core::model::motor::step_response(&p.motor, 3.0, t);
        assert!((w[k] - exact).abs() < 1e-9 * 884.956, "t = {t}: {} against {exact}", w[k]);
    }
}

#[test]
fn the_coupled_drive_on_the_ground_is_mirror_symmetric_and_its_audit_closes() {
    let mut p = Params::table1();
    p.motor.duty = DutySchedule::constant(1.0);
    let a = run(&p, 1.0, 1000.0);
    let b = run(&mirrored(&p), 1.0, 1000.0);
    assert!(a.stats.events > 1000);
    let worst = col(&a, "x_m").iter().zip(col(&b, "x_m")).map(|(u, v)| (u + v).abs()).fold(0.0, f64::max);
    assert!(worst < 1e-9, "x mismatch {worst:e}");
    // Over 10 s at the default tolerances the system's audit closes to 1e-6 of the energy drawn.
    let long = run(&p, 10.0, 100.0);
    let audit = long.summary.audit;
    assert!(audit.system && audit.energy_drawn_j > 0.01, "{audit:?}");
    assert!(audit.energy_created_j.abs() <= 1e-6 * audit.energy_drawn_j, "{audit:?}");
}
