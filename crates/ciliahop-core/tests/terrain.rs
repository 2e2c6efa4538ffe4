//! A cilium's tip on a circular rock: the ground under it, the contact point, the anchored law's
//! force and its slip part in the local frame, against the closed form of the cap (docs/model.md,
//! "Terrain"). The expected values are written from the geometry of the circle, not from the
//! core's code.

use std::sync::Arc;

use ciliahop_core::contact::anchored::{anchor_index, AnchoredLaw, TipMode, EPS_M, SLOTS};
use ciliahop_core::ground::terrain::{FrictionPatch, Piece, Rock, Shape, Terrain, TerrainSpec};
use ciliahop_core::ground::Surface;
use ciliahop_core::model::cilia::Pose;
use ciliahop_core::model::{idx, BodyLoad};
use ciliahop_core::params::Params;
use ciliahop_core::system::Model;

/// A cap of radius 10 mm standing 4 mm out of level ground at x = 0.1 m: its centre is
/// (0.1, −6 mm), its feet 8 mm either side; a friction patch μ0 = 0.5 on its right flank.
const XC: f64 = 0.1;
const RADIUS: f64 = 0.01;
const HEIGHT: f64 = 0.004;
const ZC: f64 = HEIGHT - RADIUS;
const PATCH_MU0: f64 = 0.5;

fn on_a_rock() -> Params {
    let spec = TerrainSpec {
        points_m: vec![],
        rocks: vec![Rock { x_m: XC, radius_m: RADIUS, height_m: HEIGHT }],
        friction_patches: vec![FrictionPatch { x_from_m: XC + 0.001, x_to_m: XC + 0.005, mu0: PATCH_MU0 }],
    };
    let mut p = Params::table1();
    p.surface = Surface::Terrain(Arc::new(Terrain::new(&spec).unwrap()));
    p
}

/// The point of the cap at angle a from its top (clockwise), its outward normal and its tangent.
fn on_cap(a: f64) -> ([f64; 2], [f64; 2], [f64; 2]) {
    let (s, c) = a.sin_cos();
    ([XC + RADIUS * s, ZC + RADIUS * c], [s, c], [c, -s])
}

fn close(a: f64, b: f64, tolerance: f64) -> bool {
    (a - b).abs() <= tolerance
}

#[test]
fn the_ground_on_a_cap_is_the_circle() {
    let p = on_a_rock();
    for a in [-0.8, -0.3, 0.0, 0.2, 0.35, 0.6, 0.9] {
        let ([x, z], n, t) = on_cap(a);
        let g = p.surface.ground(x);
        assert!(close(g.height_m, z, 1e-16), "a = {a}: height {} vs {z}", g.height_m);
        for k in 0..2 {
            assert!(close(g.normal[k], n[k], 1e-14), "a = {a}: normal {:?} vs {n:?}", g.normal);
            assert!(close(g.tangent[k], t[k], 1e-14), "a = {a}: tangent {:?} vs {t:?}", g.tangent);
        }
        // The tip moves along (1, dz/dx) = (1, −tan a).
        assert!(close(g.along[1], -a.tan(), 1e-13), "a = {a}");
    }
    // Beyond the feet (8 mm out) the ground is level again.
    let g = p.surface.ground(XC + 0.0085);
    assert_eq!((g.height_m, g.normal), (0.0, [0.0, 1.0]));
}

/// The body placed so that cilium 0's root is at `length` from the cap point at angle `a`,
/// along ψ (e_r = (cos ψ, sin ψ) from the tip to the root), with body rates.
struct Pressed {
    p: Params,
    y: Vec<f64>,
    tip: [f64; 2],
    normal: [f64; 2],
    tangent: [f64; 2],
    psi: f64,
    length: f64,
    root_velocity: [f64; 2],
}

fn pressed(a: f64, psi: f64, length: f64) -> Pressed {
    let p = on_a_rock();
    let c = &p.cilia[0];
    let (theta, vx, vz, w) = (0.02f64, 2e-3, -1e-3, 0.3);
    let (tip, normal, tangent) = on_cap(a);
    let root = [tip[0] + length * psi.cos(), tip[1] + length * psi.sin()];
    let (st, ct) = theta.sin_cos();
    let offset = [c.root_x_m * ct - c.root_z_m * st, c.root_x_m * st + c.root_z_m * ct];
    let mut y = vec![0.0; Model::new(&p).dimension()];
    y[idx::X] = root[0] - offset[0];
    y[idx::Z] = root[1] - offset[1];
    y[idx::THETA] = theta;
    y[idx::VX] = vx;
    y[idx::VZ] = vz;
    y[idx::THETA_DOT] = w;
    y[anchor_index(0)] = tip[0];
    let root_velocity = [vx - w * offset[1], vz + w * offset[0]];
    Pressed { p, y, tip, normal, tangent, psi, length, root_velocity }
}

/// Eq. 6 with the shape of a cilium whose tip is held at rest: F⁰ = F_h e_r + F_φ e_t.
fn rest_force(s: &Pressed) -> [f64; 2] {
    let c = &s.p.cilia[0];
    let (e_r, e_t) = ([s.psi.cos(), s.psi.sin()], [-s.psi.sin(), s.psi.cos()]);
    let theta = s.y[idx::THETA];
    let [rvx, rvz] = s.root_velocity;
    let length_rate = e_r[0] * rvx + e_r[1] * rvz;
    let bend_rate = (e_r[0] * rvz - e_r[1] * rvx) / s.length - s.y[idx::THETA_DOT];
    let f_h = c.stiffness_n_m * (c.length_m - s.length) - c.damping_n_s_m * length_rate;
    let f_phi =
        (-c.rot_stiffness_n_m_rad * (s.psi - theta - c.angle_rad) - c.rot_damping_n_m_s_rad * bend_rate) / s.length;
    [f_h * e_r[0] + f_phi * e_t[0], f_h * e_r[1] + f_phi * e_t[1]]
}

/// F¹ = ∂F/∂ξ̇ with the tip moving at ξ̇ τ, τ = (1, −tan a): c_h (e_r·τ) e_r + (c_φ/h*²)(e_r × τ) e_t.
fn slip_force(s: &Pressed) -> [f64; 2] {
    let c = &s.p.cilia[0];
    let (e_r, e_t) = ([s.psi.cos(), s.psi.sin()], [-s.psi.sin(), s.psi.cos()]);
    let tau = [1.0, s.tangent[1] / s.tangent[0]];
    let radial = c.damping_n_s_m * (e_r[0] * tau[0] + e_r[1] * tau[1]);
    let bending = c.rot_damping_n_m_s_rad * (e_r[0] * tau[1] - e_r[1] * tau[0]) / (s.length * s.length);
    [radial * e_r[0] + bending * e_t[0], radial * e_r[1] + bending * e_t[1]]
}

fn dot(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

/// The law's view of cilium 0 in `mode` (the other cilia in the air).
fn evaluate(s: &Pressed, mode: TipMode) -> ciliahop_core::contact::anchored::TipState {
    let mut law = AnchoredLaw::new(&s.p);
    law.modes[0] = mode;
    let piece = s.p.surface.piece_toward(s.tip[0], 1.0);
    law.pieces[0] = [piece, piece];
    let mut dy = vec![0.0; s.y.len()];
    let mut load = BodyLoad::default();
    law.contribute_tips(&s.p, &s.p.surface, 0.0, &s.y, &Pose::of_state(&s.y), &mut load, &mut dy);
    assert_eq!(dy[anchor_index(0)], law.tips[0].slip_m_s);
    law.tips[0]
}

#[test]
fn a_stuck_tip_on_a_cap_transmits_the_rest_force_in_the_caps_frame() {
    // On the right flank, 0.3 rad from the top (on the patch), the cilium shortened by 0.46 mm.
    let s = pressed(0.3, 1.15, 0.0155);
    let tip = evaluate(&s, TipMode::Stick);
    // The contact point is the cap's point under the anchor.
    assert!(close(tip.tip_x_m, s.tip[0], 0.0) && close(tip.tip_z_m, s.tip[1], 1e-16), "{tip:?}");
    let f0 = rest_force(&s);
    let scale = f0[0].abs().max(f0[1].abs());
    assert!(scale > 0.5, "a 0.46 mm compression at 2e3 N/m: {scale} N");
    for k in 0..2 {
        assert!(close(tip.force_n[k], f0[k], 1e-11 * scale), "{:?} vs {f0:?}", tip.force_n);
    }
    // Its components along the cap's normal and tangent.
    assert!(close(tip.normal_n, dot(f0, s.normal), 1e-11 * scale));
    assert!(close(tip.tangential_n, dot(f0, s.tangent), 1e-11 * scale));
    assert_eq!(tip.slip_m_s, 0.0);
}

#[test]
fn a_sliding_tip_on_a_cap_holds_the_patch_cone_edge_with_the_slip_force_along_the_arc() {
    let s = pressed(0.3, 1.15, 0.0155);
    let (f0, f1) = (rest_force(&s), slip_force(&s));
    let (f0t, f0n, f1t, f1n) = (dot(f0, s.tangent), dot(f0, s.normal), dot(f1, s.tangent), dot(f1, s.normal));
    for (mode, mu) in [(TipMode::SlipForward, PATCH_MU0), (TipMode::SlipBackward, -PATCH_MU0)] {
        // F_t = ∓μ F_n with F = F⁰ + ξ̇ F¹: ξ̇ = −(F⁰_t + μ F⁰_n)/(F¹_t + μ F¹_n) (μ → −μ backward).
        let slip = -(f0t + mu * f0n) / (f1t + mu * f1n);
        // The patch matters: with the cilium's own μ0 the slip would differ by far more than that.
        let own = s.p.cilia[0].friction_mu0 * mu.signum();
        assert!((slip + (f0t + own * f0n) / (f1t + own * f1n)).abs() > 0.1 * slip.abs());
        let tip = evaluate(&s, mode);
        assert!(close(tip.slip_m_s, slip, 1e-10 * slip.abs()), "{mode:?}: ξ̇ {} vs {slip}", tip.slip_m_s);
        let force = [f0[0] + slip * f1[0], f0[1] + slip * f1[1]];
        let scale = force[0].abs().max(force[1].abs());
        for k in 0..2 {
            assert!(close(tip.force_n[k], force[k], 1e-10 * scale), "{mode:?}: {:?} vs {force:?}", tip.force_n);
        }
        assert!(close(tip.tangential_n, -mu * tip.normal_n, 1e-10 * scale), "{mode:?}: on the cone's edge");
    }
}

#[test]
fn an_airborne_tip_touches_down_on_the_cap() {
    // Cilium 0 undeformed in the air above the cap's right flank: its touch-down function is
    // the tip's height above the circle, T_z − (z_c + √(r² − (T_x − x_c)²)), less ε.
    let s = pressed(0.3, 1.15, 0.0155);
    let c = &s.p.cilia[0];
    let law = AnchoredLaw::new(&s.p);
    let (theta, root) = (s.y[idx::THETA], [s.tip[0] + s.length * s.psi.cos(), s.tip[1] + s.length * s.psi.sin()]);
    let free = [root[0] - c.length_m * (theta + c.angle_rad).cos(), root[1] - c.length_m * (theta + c.angle_rad).sin()];
    assert!((free[0] - XC).abs() < 0.006, "above the cap: {free:?}");
    let above = free[1] - (ZC + (RADIUS * RADIUS - (free[0] - XC).powi(2)).sqrt());
    let value = law.slot_alone(&s.p, &s.p.surface, 0.0, &s.y, 0);
    assert!(close(value, above + EPS_M, 1e-15), "{value} vs {above}");
    // Only slot 0 is watched in the air, the kink slot in none but the slides.
    assert_eq!(law.slot_alone(&s.p, &s.p.surface, 0.0, &s.y, SLOTS - 1), f64::INFINITY);
}

#[test]
fn a_tip_stuck_in_a_steps_foot_slides_back_up_the_riser_judged_on_the_riser() {
    // A step down toward +x: 1 mm over 0.1 mm (slope −10), its foot at x = 0.1 between the
    // riser (behind) and level ground (ahead). Cilium 0's tip stuck in the foot with its length
    // unchanged and bent 0.05 rad beyond φ: the bending alone presses it on the riser, beyond
    // that face's backward edge.
    let spec = TerrainSpec { points_m: vec![[0.0999, 1e-3], [0.1, 0.0]], ..TerrainSpec::default() };
    let mut p = Params::table1();
    p.surface = Surface::Terrain(Arc::new(Terrain::new(&spec).unwrap()));
    let c = p.cilia[0].clone();
    let psi = c.angle_rad + 0.05;
    let (e_r, e_t) = ([psi.cos(), psi.sin()], [-psi.sin(), psi.cos()]);
    let mut y = vec![0.0; Model::new(&p).dimension()];
    y[idx::X] = 0.1 + c.length_m * e_r[0] - c.root_x_m;
    y[idx::Z] = c.length_m * e_r[1] - c.root_z_m;
    y[anchor_index(0)] = 0.1;
    let (riser, level) = (p.surface.piece_toward(0.1, -1.0), p.surface.piece_toward(0.1, 1.0));
    assert_eq!((riser, level), (1, 2));

    // The closed form on the riser: τ = (1, −10), t̂ = τ/|τ|, n̂ = (−t̂_z, t̂_x).
    let (tau, norm) = ([1.0, -10.0], 101f64.sqrt());
    let (t, n) = ([tau[0] / norm, tau[1] / norm], [-tau[1] / norm, tau[0] / norm]);
    let f_phi = -c.rot_stiffness_n_m_rad * 0.05 / c.length_m;
    let f0 = [f_phi * e_t[0], f_phi * e_t[1]];
    let mu = c.friction_mu0;
    let backward_edge = mu * dot(f0, n) - dot(f0, t);
    assert!(backward_edge < 0.0 && dot(f0, n) > 0.0 && dot(f0, [1.0, 0.0]) + mu * dot(f0, [0.0, 1.0]) > 0.0);
    // F¹ along the riser gives a positive denominator and F_n ≥ 0 in the slip; along the level
    // ground (the piece ahead) it would not: the slip must be judged with the riser's tangent.
    let f1 = |tau: [f64; 2]| {
        let radial = c.damping_n_s_m * dot(e_r, tau);
        let bending = c.rot_damping_n_m_s_rad * (e_r[0] * tau[1] - e_r[1] * tau[0]) / (c.length_m * c.length_m);
        [radial * e_r[0] + bending * e_t[0], radial * e_r[1] + bending * e_t[1]]
    };
    let denominator = |f1: [f64; 2]| dot(f1, t) - mu * dot(f1, n);
    let (along_riser, along_level) = (f1(tau), f1([1.0, 0.0]));
    assert!(denominator(along_riser) > 0.0 && denominator(along_level) < 0.0);
    assert!(dot(f0, n) * denominator(along_riser) + backward_edge * dot(along_riser, n) > 0.0);

    let mut law = AnchoredLaw::new(&p);
    law.modes[0] = TipMode::Stick;
    law.pieces[0] = [riser, level];
    let mut fired = vec![false; SLOTS * p.cilia.len()];
    fired[1] = true; // stick's backward edge
    let surface = p.surface.clone();
    law.decide(&p, &surface, 0.0, &mut y, &fired, false);
    assert_eq!(law.modes[0], TipMode::SlipBackward);
    assert_eq!(law.pieces[0], [riser, riser]);
    assert_eq!(law.jams, 0);
}

/// A small generator of uniform numbers in [0, 1) (SplitMix64), so that the cases are fixed.
struct Uniform(u64);

impl Uniform {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Random terrains of overlapping rocks on a rough polyline with patches: the envelope
/// construction (`Terrain::new`) gives exactly the pieces of the exhaustive one.
#[test]
fn the_fast_construction_gives_the_pieces_of_the_exhaustive_one() {
    let mut u = Uniform(23);
    let (mut total_pieces, mut total_arcs) = (0, 0);
    for case in 0..60 {
        let points = if case % 3 == 0 {
            vec![]
        } else {
            (0..40).map(|k| [0.01 * k as f64 + 0.004 * u.next(), 0.003 * (u.next() - 0.5)]).collect()
        };
        let rocks = (0..5 + case * 8)
            .map(|_| {
                let radius_m = 0.002 + 0.03 * u.next().powi(3);
                Rock { x_m: 0.4 * u.next(), radius_m, height_m: radius_m * (0.05 + 0.9 * u.next()) }
            })
            .collect();
        let friction_patches = vec![
            FrictionPatch { x_from_m: 0.05, x_to_m: 0.1 + 0.05 * u.next(), mu0: 0.4 },
            FrictionPatch { x_from_m: 0.2, x_to_m: 0.3, mu0: 0.1 },
        ];
        let spec = TerrainSpec { points_m: points, rocks, friction_patches };
        let fast = Terrain::new(&spec).unwrap();
        let reference = Terrain::new_exhaustive(&spec).unwrap();
        let (a, b) = (fast.pieces(), reference.pieces());
        // Equal as written (Debug prints every float exactly; μ0 NaN outside patches equals itself).
        let same = |p: &Piece, q: &Piece| format!("{p:?}") == format!("{q:?}");
        let first = a.iter().zip(b).position(|(p, q)| !same(p, q)).unwrap_or(a.len().min(b.len()));
        assert_eq!(a.len(), b.len(), "case {case}: piece {first}: {:?} vs {:?}", a.get(first), b.get(first));
        assert!(first == a.len(), "case {case}: piece {first}: {:?} vs {:?}", a[first], b[first]);
        assert_eq!(fast.peaks(), reference.peaks(), "case {case}");
        total_pieces += a.len();
        total_arcs += a.iter().filter(|p| matches!(p.shape, Shape::Arc { .. })).count();
    }
    // The cases are not trivial: nearly two thousand pieces, most of them arcs.
    assert!(total_pieces > 1500 && 2 * total_arcs > total_pieces, "{total_pieces} pieces, {total_arcs} arcs");
}

/// Not a test but a measurement (`cargo test --release -p ciliahop-core --test terrain --
/// --ignored --nocapture`): the time of both constructions on dense fields of 5-50 mm rocks
/// (the truncated power law with α = 2.65) on one metre, and that their pieces agree.
#[test]
#[ignore]
fn construction_times() {
    let mut u = Uniform(1);
    for n in [1000, 2000, 5000, 10_000, 20_000] {
        let (alpha, low, high) = (2.65f64, 0.005f64.powf(-2.65), 0.05f64.powf(-2.65));
        let rocks = (0..n)
            .map(|_| {
                let x_m = 0.15 + u.next();
                let d = (low - u.next() * (low - high)).powf(-1.0 / alpha);
                Rock { x_m, radius_m: d / 2.0, height_m: 0.25 * d }
            })
            .collect();
        let spec = TerrainSpec { points_m: vec![], rocks, friction_patches: vec![] };
        let start = std::time::Instant::now();
        let fast = Terrain::new(&spec).unwrap();
        let fast_s = start.elapsed().as_secs_f64();
        let start = std::time::Instant::now();
        let reference = Terrain::new_exhaustive(&spec).unwrap();
        let exhaustive_s = start.elapsed().as_secs_f64();
        let same = format!("{:?}", fast.pieces()) == format!("{:?}", reference.pieces());
        println!(
            "{n:6} rocks: envelope {fast_s:.4} s, exhaustive {exhaustive_s:.3} s, {} pieces, same: {same}",
            fast.pieces().len()
        );
    }
}
