//! Thin PyO3 binding of ciliahop-core: resolved-parameter dicts in, NumPy arrays out, the GIL
//! released while the core runs. The rules across keys are the core's (`contact::validate`);
//! `ciliahop.config` maps its refusals to the keys, files and lines users wrote. This layer
//! only converts types.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{channel, RecvTimeoutError};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use ciliahop_core::contact::anchored::{AnchoredState, Flight, TipMode};
use ciliahop_core::contact::printed::Mode;
use ciliahop_core::contact::printed::PrintedState;
use ciliahop_core::contact::start::StartReport;
use ciliahop_core::contact::LawState;
use ciliahop_core::contact::MODE_NAMES;
use ciliahop_core::control::{ControlState, Observation};
use ciliahop_core::events::EventKind;
use ciliahop_core::ground::terrain::{FrictionPatch, Rock, Terrain, TerrainSpec};
use ciliahop_core::ground::Surface;
use ciliahop_core::model::idx;
use ciliahop_core::params::{
    Body, BodyContact, Cilium, Contact, ContactLawKind, Control, ControlKind, DutySchedule, Eccentric, FrictionLaw,
    InitialHeight, Method, Motor, Params, PwmEdges, ReactionTorque, SolverOptions, Stops, TipFriction,
};
use ciliahop_core::record::{Figure, Recording, Summary};
use ciliahop_core::state::{SegmentState, StepState};
use ciliahop_core::{HybridState, Observer, Run, RunOptions};
use numpy::{IntoPyArray, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::{PyKeyError, PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use rayon::prelude::*;

fn section<'py>(params: &Bound<'py, PyDict>, name: &str) -> PyResult<Bound<'py, PyDict>> {
    params
        .get_item(name)?
        .ok_or_else(|| PyKeyError::new_err(format!("missing section `{name}`")))?
        .downcast_into::<PyDict>()
        .map_err(|_| PyTypeError::new_err(format!("section `{name}` must be a dict")))
}

thread_local! {
    /// The config keys `to_params` reads, while `config_keys` listens.
    static KEYS_READ: std::cell::RefCell<Option<Vec<String>>> = const { std::cell::RefCell::new(None) };
}

fn item<'py>(sec: &Bound<'py, PyDict>, section: &str, key: &str) -> PyResult<Bound<'py, PyAny>> {
    KEYS_READ.with(|k| {
        if let Some(keys) = k.borrow_mut().as_mut() {
            keys.push(format!("{section}.{key}"));
        }
    });
    sec.get_item(key)?.ok_or_else(|| PyKeyError::new_err(format!("missing key `{section}.{key}`")))
}

/// The dotted config keys the binding reads from a resolved dict, in its order: the tests
/// check them against `ciliahop.config`'s keys, so that the two cannot drift apart.
#[pyfunction]
fn config_keys(params: &Bound<'_, PyDict>) -> PyResult<Vec<String>> {
    KEYS_READ.with(|k| *k.borrow_mut() = Some(Vec::new()));
    let parsed = to_params(params);
    let keys = KEYS_READ.with(|k| k.borrow_mut().take()).unwrap_or_default();
    parsed.map(|_| keys)
}

fn float(sec: &Bound<'_, PyDict>, section: &str, key: &str) -> PyResult<f64> {
    item(sec, section, key)?
        .extract::<f64>()
        .map_err(|_| PyTypeError::new_err(format!("`{section}.{key}` must be a number")))
}

fn floats(sec: &Bound<'_, PyDict>, section: &str, key: &str, count: usize) -> PyResult<Vec<f64>> {
    let v: Vec<f64> = item(sec, section, key)?
        .extract()
        .map_err(|_| PyTypeError::new_err(format!("`{section}.{key}` must be a list of numbers")))?;
    if v.len() != count {
        return Err(PyValueError::new_err(format!("`{section}.{key}` has {} values, cilia.count is {count}", v.len())));
    }
    Ok(v)
}

fn text(sec: &Bound<'_, PyDict>, section: &str, key: &str) -> PyResult<String> {
    item(sec, section, key)?
        .extract::<String>()
        .map_err(|_| PyTypeError::new_err(format!("`{section}.{key}` must be a string")))
}

fn flag(sec: &Bound<'_, PyDict>, section: &str, key: &str) -> PyResult<bool> {
    item(sec, section, key)?
        .extract::<bool>()
        .map_err(|_| PyTypeError::new_err(format!("`{section}.{key}` must be true or false")))
}

/// A key that may be absent (the sections and keys that came with terrain): None when it is.
fn optional<'py>(sec: &Bound<'py, PyDict>, section: &str, key: &str) -> PyResult<Option<Bound<'py, PyAny>>> {
    if sec.contains(key)? {
        item(sec, section, key).map(Some)
    } else {
        Ok(None)
    }
}

fn optional_float(sec: &Bound<'_, PyDict>, section: &str, key: &str, default: f64) -> PyResult<f64> {
    match optional(sec, section, key)? {
        Some(v) => v.extract::<f64>().map_err(|_| PyTypeError::new_err(format!("`{section}.{key}` must be a number"))),
        None => Ok(default),
    }
}

/// Rows of `W` numbers (`terrain.points_m`, `terrain.rocks`, ...): a float array of shape (n, W)
/// (read directly: a profile of 40,001 points) or a list of rows.
fn rows<const W: usize>(sec: &Bound<'_, PyDict>, section: &str, key: &str) -> PyResult<Vec<[f64; W]>> {
    let Some(value) = optional(sec, section, key)? else { return Ok(vec![]) };
    let bad = || PyTypeError::new_err(format!("`{section}.{key}` must be a list of rows of {W} numbers"));
    if let Ok(array) = value.extract::<PyReadonlyArray2<'_, f64>>() {
        let array = array.as_array();
        if array.nrows() > 0 && array.ncols() != W {
            return Err(bad());
        }
        return Ok(array.rows().into_iter().map(|r| std::array::from_fn(|k| r[k])).collect());
    }
    let rows: Vec<Vec<f64>> = value.extract().map_err(|_| bad())?;
    rows.iter().map(|r| <[f64; W]>::try_from(r.as_slice()).map_err(|_| bad())).collect()
}

/// The last terrain built, reused while the next run's is the same: a run's config is
/// validated, started and run with one terrain, which costs tens of ms to build.
static LAST_TERRAIN: Mutex<Option<(TerrainSpec, Arc<Terrain>)>> = Mutex::new(None);

/// The `terrain` section (already composed by `ciliahop.terrain`): a polyline, rock caps
/// [x_m, radius_m, height_m] and friction patches [x_from_m, x_to_m, mu0]; all empty: flat.
fn to_surface(params: &Bound<'_, PyDict>) -> PyResult<Surface> {
    if !params.contains("terrain")? {
        return Ok(Surface::Flat);
    }
    let t = section(params, "terrain")?;
    let spec = TerrainSpec {
        points_m: rows::<2>(&t, "terrain", "points_m")?,
        rocks: rows::<3>(&t, "terrain", "rocks")?
            .into_iter()
            .map(|[x_m, radius_m, height_m]| Rock { x_m, radius_m, height_m })
            .collect(),
        friction_patches: rows::<3>(&t, "terrain", "friction_patches")?
            .into_iter()
            .map(|[x_from_m, x_to_m, mu0]| FrictionPatch { x_from_m, x_to_m, mu0 })
            .collect(),
    };
    if spec == TerrainSpec::default() {
        return Ok(Surface::Flat);
    }
    let mut last = LAST_TERRAIN.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
    if let Some((built_from, terrain)) = last.as_ref() {
        if *built_from == spec {
            return Ok(Surface::Terrain(Arc::clone(terrain)));
        }
    }
    let terrain = Arc::new(Terrain::new(&spec).map_err(PyValueError::new_err)?);
    *last = Some((spec, Arc::clone(&terrain)));
    Ok(Surface::Terrain(terrain))
}

fn choice<T: Copy>(value: &str, key: &str, options: &[(&str, T)]) -> PyResult<T> {
    options.iter().find(|(name, _)| *name == value).map(|&(_, v)| v).ok_or_else(|| {
        let valid: Vec<&str> = options.iter().map(|(n, _)| *n).collect();
        PyValueError::new_err(format!("`{key}` = {value:?}: valid values are {valid:?}"))
    })
}

/// The resolved nested dict of `ciliahop.config` → core parameters.
fn to_params(params: &Bound<'_, PyDict>) -> PyResult<Params> {
    let b = section(params, "body")?;
    let z0_item = item(&b, "body", "z0_m")?;
    let z0 = if let Ok(s) = z0_item.extract::<String>() {
        if s != "equilibrium" {
            return Err(PyValueError::new_err(format!("`body.z0_m` = {s:?}: give a number or \"equilibrium\"")));
        }
        InitialHeight::Equilibrium
    } else {
        InitialHeight::Fixed(
            z0_item
                .extract::<f64>()
                .map_err(|_| PyTypeError::new_err("`body.z0_m` must be a number or \"equilibrium\""))?,
        )
    };
    let body = Body {
        mass_kg: float(&b, "body", "mass_kg")?,
        inertia_kg_m2: float(&b, "body", "inertia_kg_m2")?,
        x0_m: float(&b, "body", "x0_m")?,
        z0,
        theta0_rad: float(&b, "body", "theta0_rad")?,
        vx0_m_s: optional_float(&b, "body", "vx0_m_s", 0.0)?,
        vz0_m_s: optional_float(&b, "body", "vz0_m_s", 0.0)?,
    };
    let env = section(params, "environment")?;
    let c = section(params, "cilia")?;
    let count: usize = item(&c, "cilia", "count")?
        .extract()
        .map_err(|_| PyTypeError::new_err("`cilia.count` must be a positive integer"))?;
    let list = |key: &str| floats(&c, "cilia", key, count);
    let (length, angle, rx, rz) = (list("length_m")?, list("angle_deg")?, list("root_x_m")?, list("root_z_m")?);
    let (k, ch, kr, cr, mu) = (
        list("stiffness_n_m")?,
        list("damping_n_s_m")?,
        list("rot_stiffness_n_m_rad")?,
        list("rot_damping_n_m_s_rad")?,
        list("friction_mu0")?,
    );
    let cilia: Vec<Cilium> =
        (0..count).map(|i| Cilium::new(length[i], angle[i], rx[i], rz[i], k[i], ch[i], kr[i], cr[i], mu[i])).collect();
    let m = section(params, "motor")?;
    let duty_error = || PyTypeError::new_err("`motor.duty` must be a list of [t_s, duty] pairs");
    let duty_points: Vec<(f64, f64)> = item(&m, "motor", "duty")?
        .extract::<Vec<Vec<f64>>>()
        .map_err(|_| duty_error())?
        .into_iter()
        .map(|pair| if pair.len() == 2 { Ok((pair[0], pair[1])) } else { Err(duty_error()) })
        .collect::<PyResult<_>>()?;
    let motor = Motor {
        eccentric_mass_kg: float(&m, "motor", "eccentric_mass_kg")?,
        eccentric_radius_m: float(&m, "motor", "eccentric_radius_m")?,
        shaft_offset_m: float(&m, "motor", "shaft_offset_m")?,
        force_point_x_m: float(&m, "motor", "force_point_x_m")?,
        force_point_z_m: float(&m, "motor", "force_point_z_m")?,
        back_emf_v_s_rad: float(&m, "motor", "back_emf_v_s_rad")?,
        torque_constant_n_m_a: float(&m, "motor", "torque_constant_n_m_a")?,
        resistance_ohm: float(&m, "motor", "resistance_ohm")?,
        inductance_h: float(&m, "motor", "inductance_h")?,
        rotor_inertia_kg_m2: float(&m, "motor", "rotor_inertia_kg_m2")?,
        viscous_damping_n_m_s_rad: float(&m, "motor", "viscous_damping_n_m_s_rad")?,
        initial_angle_rad: float(&m, "motor", "initial_angle_rad")?,
        supply_voltage_v: float(&m, "motor", "supply_voltage_v")?,
        duty: DutySchedule { points: duty_points },
        reaction_torque: choice(
            &text(&m, "motor", "reaction_torque")?,
            "motor.reaction_torque",
            &[("physical", ReactionTorque::Physical), ("paper", ReactionTorque::Paper), ("off", ReactionTorque::Off)],
        )?,
        gravity_load_torque: flag(&m, "motor", "gravity_load_torque")?,
        eccentric: choice(
            &text(&m, "motor", "eccentric")?,
            "motor.eccentric",
            &[("coupled", Eccentric::Coupled), ("centrifugal", Eccentric::Centrifugal)],
        )?,
        pwm_hz: optional_float(&m, "motor", "pwm_hz", 0.0)?,
        pwm_edges: match optional(&m, "motor", "pwm_edges")? {
            Some(v) => choice(
                &v.extract::<String>().map_err(|_| PyTypeError::new_err("`motor.pwm_edges` must be a string"))?,
                "motor.pwm_edges",
                &[("auto", PwmEdges::Auto), ("resolved", PwmEdges::Resolved), ("averaged", PwmEdges::Averaged)],
            )?,
            None => PwmEdges::Auto,
        },
    };
    let ct = section(params, "contact")?;
    let law = text(&ct, "contact", "friction_law")?;
    let friction_law = match law.as_str() {
        "coulomb" => FrictionLaw::Coulomb,
        "smooth" => FrictionLaw::Smooth { velocity_m_s: float(&ct, "contact", "smooth_velocity_m_s")? },
        other => choice(other, "contact.friction_law", &[("coulomb", FrictionLaw::Coulomb)])?,
    };
    let contact = Contact {
        law: choice(
            &text(&ct, "contact", "law")?,
            "contact.law",
            &[("anchored", ContactLawKind::Anchored), ("printed", ContactLawKind::Printed)],
        )?,
        tip_friction: choice(
            &text(&ct, "contact", "tip_friction")?,
            "contact.tip_friction",
            &[("isotropic", TipFriction::Isotropic), ("eq7", TipFriction::Eq7)],
        )?,
        friction_law,
        unilateral: flag(&ct, "contact", "unilateral")?,
    };
    let s = section(params, "solver")?;
    let solver = SolverOptions {
        method: choice(
            &text(&s, "solver", "method")?,
            "solver.method",
            &[
                ("dopri5", Method::Dopri5),
                ("dop853", Method::Dop853),
                ("rk4", Method::Rk4),
                ("segmented", Method::Segmented),
            ],
        )?,
        rtol: float(&s, "solver", "rtol")?,
        atol: float(&s, "solver", "atol")?,
        max_step_s: float(&s, "solver", "max_step_s")?,
        first_step_s: float(&s, "solver", "first_step_s")?,
        max_steps: item(&s, "solver", "max_steps")?
            .extract()
            .map_err(|_| PyTypeError::new_err("`solver.max_steps` must be a positive integer"))?,
        fixed_step_s: float(&s, "solver", "fixed_step_s")?,
        event_tolerance_s: float(&s, "solver", "event_tolerance_s")?,
    };
    let mut body_contact = BodyContact::around(&cilia);
    let outline = rows::<2>(&b, "body", "outline_m")?;
    if !outline.is_empty() {
        body_contact.outline_m = outline;
    }
    body_contact.stiffness_n_m = optional_float(&b, "body", "contact_stiffness_n_m", body_contact.stiffness_n_m)?;
    body_contact.damping_s_m = optional_float(&b, "body", "contact_damping_s_m", body_contact.damping_s_m)?;
    body_contact.friction_mu = optional_float(&b, "body", "contact_friction_mu", body_contact.friction_mu)?;
    body_contact.slip_speed_m_s = optional_float(&b, "body", "contact_slip_speed_m_s", body_contact.slip_speed_m_s)?;
    let mut stops = Stops {
        escape_speed_m_s: optional_float(&env, "environment", "escape_speed_m_s", f64::INFINITY)?,
        stop_at_escape: match optional(&env, "environment", "stop_at_escape")? {
            Some(v) => v
                .extract::<bool>()
                .map_err(|_| PyTypeError::new_err("`environment.stop_at_escape` must be true or false"))?,
            None => false,
        },
        ..Stops::default()
    };
    if params.contains("run")? {
        let r = section(params, "run")?;
        stops.target_x_m = optional_float(&r, "run", "target_x_m", stops.target_x_m)?;
        stops.stuck_window_s = optional_float(&r, "run", "stuck_window_s", stops.stuck_window_s)?;
        stops.stuck_progress_m = optional_float(&r, "run", "stuck_progress_m", stops.stuck_progress_m)?;
    }
    let mut control = Control::default();
    if params.contains("control")? {
        let c = section(params, "control")?;
        control.kind = choice(
            &text(&c, "control", "kind")?,
            "control.kind",
            &[("feedforward", ControlKind::Feedforward), ("speed", ControlKind::Speed), ("goto", ControlKind::Goto)],
        )?;
        let get = |key: &str, default: f64| optional_float(&c, "control", key, default);
        control.rate_hz = get("rate_hz", control.rate_hz)?;
        control.target_speed_m_s = get("target_speed_m_s", control.target_speed_m_s)?;
        control.kp_s_m = get("kp_s_m", control.kp_s_m)?;
        control.ki_1_m = get("ki_1_m", control.ki_1_m)?;
        control.duty_min = get("duty_min", control.duty_min)?;
        control.duty_max = get("duty_max", control.duty_max)?;
        control.speed_filter_s = get("speed_filter_s", control.speed_filter_s)?;
        control.goto_speed_m_s = get("goto_speed_m_s", control.goto_speed_m_s)?;
        control.goto_decel_m_s2 = get("goto_decel_m_s2", control.goto_decel_m_s2)?;
        control.goto_stop_short_m = get("goto_stop_short_m", control.goto_stop_short_m)?;
        control.goto_band_m = get("goto_band_m", control.goto_band_m)?;
    }
    let p = Params {
        control,
        surface: to_surface(params)?,
        body_contact,
        stops,
        body,
        gravity_m_s2: float(&env, "environment", "gravity_m_s2")?,
        slope_rad: float(&env, "environment", "slope_deg")?.to_radians(),
        drag_n_s_m: float(&env, "environment", "drag_n_s_m")?,
        cilia,
        motor,
        contact,
        solver,
    };
    ciliahop_core::contact::validate(&p).map_err(|e| PyValueError::new_err(e.to_string()))?;
    Ok(p)
}

fn run_options(
    duration_s: f64,
    rate_hz: f64,
    keep_samples: bool,
    record_forces: bool,
    record_accelerations: bool,
) -> PyResult<RunOptions> {
    if !(duration_s.is_finite() && duration_s > 0.0) {
        return Err(PyValueError::new_err(format!("duration_s = {duration_s}: must be a finite number > 0")));
    }
    if !(rate_hz.is_finite() && rate_hz > 0.0) {
        return Err(PyValueError::new_err(format!("rate_hz = {rate_hz}: must be a finite number > 0")));
    }
    Ok(RunOptions {
        duration_s,
        rate_hz,
        keep_samples,
        record_forces,
        record_accelerations,
        ..RunOptions::new(duration_s, rate_hz)
    })
}

/// A finished run as the dict of `_core.pyi`'s RawResult; the column vectors move into NumPy
/// without a copy.
fn to_python<'py>(py: Python<'py>, run: Run) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    let events = PyDict::new(py);
    let log = run.event_log;
    events.set_item("t_s", log.t_s.into_pyarray(py))?;
    events.set_item("cilium", log.cilium.into_pyarray(py))?;
    events.set_item("kind_code", log.kind_code.into_pyarray(py))?;
    events.set_item("kind_names", EventKind::NAMES.to_vec())?;
    out.set_item("events", events)?;
    out.set_item("columns", columns_dict(py, run.recording)?)?;

    let summary = PyDict::new(py);
    for (name, figure) in run.summary.figures() {
        match figure {
            Figure::Real(v) => summary.set_item(name, v)?,
            Figure::Count(v) => summary.set_item(name, v)?,
        }
    }
    out.set_item("summary", summary)?;
    out.set_item("contact_law", run.law.name())?;
    out.set_item("energy_audit", if run.summary.audit.system { "system" } else { "body" })?;
    out.set_item("start", start_dict(py, &run.start)?)?;
    out.set_item("mode_names", MODE_NAMES.to_vec())?;

    let st = &run.stats;
    let stats = PyDict::new(py);
    stats.set_item("steps", st.steps)?;
    stats.set_item("short_steps", st.short_steps)?;
    stats.set_item("rejected_steps", st.rejected_steps)?;
    stats.set_item("rhs_evaluations", st.rhs_evaluations)?;
    stats.set_item("events", st.events)?;
    stats.set_item("stop_reason", st.stop_reason.name())?;
    let printed = run.law == ContactLawKind::Printed;
    for kind in EventKind::ALL {
        // Each law reports the kinds it has.
        if printed == ((kind as u8) < EventKind::TouchDown as u8) {
            stats.set_item(format!("{}_events", kind.name()), st.event_counts.get(kind))?;
        }
    }
    if !printed {
        stats.set_item("jams", st.jams)?;
    }
    out.set_item("stats", stats)?;

    match &run.error {
        None => {
            out.set_item("status", "ok")?;
            out.set_item("error", py.None())?;
        }
        Some(e) => {
            out.set_item("status", "failed")?;
            let err = PyDict::new(py);
            err.set_item("kind", e.kind())?;
            err.set_item("message", e.to_string())?;
            err.set_item("time_s", e.time_s())?;
            out.set_item("error", err)?;
        }
    }
    out.set_item("z0_m", run.z0_m)?;
    out.set_item("final_state", state_dict(py, &run.final_state)?)?;
    Ok(out)
}

/// A hybrid state as a dict of plain numbers and lists (`_core.pyi`'s RawState): it survives
/// JSON, floats by their shortest round-trip repr.
fn state_dict<'py>(py: Python<'py>, s: &HybridState) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("t_s", s.t_s)?;
    d.set_item("y", s.y.clone())?;
    d.set_item("recorded_until_s", s.recorded_until_s)?;
    d.set_item("energy_reference_j", s.energy_reference_j)?;
    let step = PyDict::new(py);
    step.set_item("h_s", s.step.h_s)?;
    step.set_item("err_previous", s.step.err_previous)?;
    step.set_item("rejected_last", s.step.rejected_last)?;
    d.set_item("step", step)?;
    let g = &s.segment;
    let segment = PyDict::new(py);
    segment.set_item("h_s", g.short.h_s)?;
    segment.set_item("err_previous", g.short.err_previous)?;
    segment.set_item("rejected_last", g.short.rejected_last)?;
    segment.set_item("short_next", g.short_next)?;
    segment.set_item("covered_s", g.covered_s)?;
    d.set_item("segment", segment)?;
    let c = &s.control;
    let control = PyDict::new(py);
    control.set_item("updates", c.updates)?;
    control.set_item("duty", c.duty)?;
    control.set_item("integral_m", c.integral_m)?;
    control.set_item("last_x_m", c.last_x_m)?;
    control.set_item("speed_m_s", c.speed_m_s)?;
    control.set_item("arrived", c.arrived)?;
    control.set_item("pwm_periods", c.pwm_periods)?;
    control.set_item("pwm_duty", c.pwm_duty)?;
    control.set_item("pwm_on", c.pwm_on)?;
    d.set_item("control", control)?;
    // As a list of ints (a Vec<u8> would become bytes).
    d.set_item("modes", s.law.mode_codes().into_iter().map(u32::from).collect::<Vec<u32>>())?;
    match &s.law {
        LawState::Printed(l) => {
            d.set_item("law", "printed")?;
            d.set_item("pieces", l.pieces.clone())?;
        }
        LawState::Anchored(l) => {
            d.set_item("law", "anchored")?;
            let flights: Vec<[f64; 4]> =
                l.flights.iter().map(|f| [f.lift_off_s, f.length_m, f.bend_rad, f.bend_at_reference_rad]).collect();
            d.set_item("flights", flights)?;
            d.set_item("pieces", l.pieces.clone())?;
            d.set_item("reference_s", l.reference_s)?;
            d.set_item("finished_flight_loss_j", l.finished_flight_loss_j)?;
        }
    }
    Ok(d)
}

/// A state dict back (ValueError naming the field that does not fit).
fn state_from_dict(d: &Bound<'_, PyDict>) -> PyResult<HybridState> {
    fn get<'py, T: FromPyObject<'py>>(d: &Bound<'py, PyDict>, key: &str) -> PyResult<T> {
        d.get_item(key)?
            .ok_or_else(|| PyValueError::new_err(format!("initial_state: no `{key}`")))?
            .extract::<T>()
            .map_err(|e| PyValueError::new_err(format!("initial_state: `{key}`: {e}")))
    }
    let step: Bound<'_, PyDict> = get(d, "step")?;
    let codes: Vec<u32> = get(d, "modes")?;
    let bad_mode =
        |c: u32| PyValueError::new_err(format!("initial_state: `modes` has code {c}, which this law has not"));
    let code = |c: u32| u8::try_from(c).map_err(|_| bad_mode(c));
    let law = match get::<String>(d, "law")?.as_str() {
        "printed" => LawState::Printed(PrintedState {
            modes: codes
                .iter()
                .map(|&c| Mode::from_code(code(c)?).ok_or_else(|| bad_mode(c)))
                .collect::<PyResult<_>>()?,
            pieces: get(d, "pieces")?,
        }),
        "anchored" => {
            let flights: Vec<[f64; 4]> = get(d, "flights")?;
            LawState::Anchored(AnchoredState {
                modes: codes
                    .iter()
                    .map(|&c| TipMode::from_code(code(c)?).ok_or_else(|| bad_mode(c)))
                    .collect::<PyResult<_>>()?,
                flights: flights
                    .iter()
                    .map(|f| Flight { lift_off_s: f[0], length_m: f[1], bend_rad: f[2], bend_at_reference_rad: f[3] })
                    .collect(),
                pieces: get(d, "pieces")?,
                reference_s: get(d, "reference_s")?,
                finished_flight_loss_j: get(d, "finished_flight_loss_j")?,
            })
        }
        other => {
            return Err(PyValueError::new_err(format!("initial_state: `law` = {other:?}: \"anchored\" or \"printed\"")))
        }
    };
    // A state saved before the drive had events: the averaged, feed-forward drive's.
    let control = match d.get_item("control")? {
        None => ControlState::default(),
        Some(c) => {
            let c: Bound<'_, PyDict> =
                c.downcast_into().map_err(|_| PyValueError::new_err("initial_state: `control` must be a dict"))?;
            ControlState {
                updates: get(&c, "updates")?,
                duty: get(&c, "duty")?,
                integral_m: get(&c, "integral_m")?,
                last_x_m: get(&c, "last_x_m")?,
                speed_m_s: get(&c, "speed_m_s")?,
                arrived: get(&c, "arrived")?,
                pwm_periods: get(&c, "pwm_periods")?,
                pwm_duty: get(&c, "pwm_duty")?,
                pwm_on: get(&c, "pwm_on")?,
            }
        }
    };
    // A state saved before the segmented integrator: its memory empty.
    let segment = match d.get_item("segment")? {
        None => SegmentState::default(),
        Some(g) => {
            let g: Bound<'_, PyDict> =
                g.downcast_into().map_err(|_| PyValueError::new_err("initial_state: `segment` must be a dict"))?;
            SegmentState {
                short: StepState {
                    h_s: get(&g, "h_s")?,
                    err_previous: get(&g, "err_previous")?,
                    rejected_last: get(&g, "rejected_last")?,
                },
                short_next: get(&g, "short_next")?,
                covered_s: get(&g, "covered_s")?,
            }
        }
    };
    Ok(HybridState {
        control,
        segment,
        t_s: get(d, "t_s")?,
        y: get(d, "y")?,
        law,
        step: StepState {
            h_s: get(&step, "h_s")?,
            err_previous: get(&step, "err_previous")?,
            rejected_last: get(&step, "rejected_last")?,
        },
        recorded_until_s: get(d, "recorded_until_s")?,
        energy_reference_j: get(d, "energy_reference_j")?,
    })
}

/// A recording's columns as NumPy arrays, moved without a copy.
fn columns_dict(py: Python<'_>, rec: Recording) -> PyResult<Bound<'_, PyDict>> {
    let columns = PyDict::new(py);
    columns.set_item("t_s", rec.t_s.into_pyarray(py))?;
    let mut state = rec.state.into_iter();
    for name in idx::NAMES.iter() {
        columns.set_item(*name, state.next().unwrap_or_default().into_pyarray(py))?;
    }
    columns.set_item("motor_torque_n_m", rec.motor_torque_n_m.into_pyarray(py))?;
    columns.set_item("voltage_v", rec.voltage_v.into_pyarray(py))?;
    columns.set_item("contacts", rec.contacts.into_pyarray(py))?;
    columns.set_item("clearance_m", rec.clearance_m.into_pyarray(py))?;
    columns.set_item("com_x_m", rec.com_x_m.into_pyarray(py))?;
    columns.set_item("com_z_m", rec.com_z_m.into_pyarray(py))?;
    columns.set_item("mechanical_energy_j", rec.mechanical_energy_j.into_pyarray(py))?;
    columns.set_item("energy_created_j", rec.energy_created_j.into_pyarray(py))?;
    // Per cilium, one column each: NAME_0, NAME_1, ...
    fn per_cilium<T: numpy::Element>(columns: &Bound<'_, PyDict>, name: &str, values: Vec<Vec<T>>) -> PyResult<()> {
        for (i, v) in values.into_iter().enumerate() {
            columns.set_item(format!("{name}_{i}"), v.into_pyarray(columns.py()))?;
        }
        Ok(())
    }
    per_cilium(&columns, "normal_force_n", rec.normal_force_n)?;
    per_cilium(&columns, "tangential_force_n", rec.tangential_force_n)?;
    per_cilium(&columns, "friction_force_n", rec.friction_force_n)?;
    per_cilium(&columns, "mode", rec.mode)?;
    per_cilium(&columns, "anchor_m", rec.anchor_m)?;
    per_cilium(&columns, "tip_x_m", rec.tip_x_m)?;
    per_cilium(&columns, "tip_z_m", rec.tip_z_m)?;
    for (name, v) in ["ax_m_s2", "az_m_s2", "theta_ddot_rad_s2"].iter().zip(rec.acceleration) {
        columns.set_item(*name, v.into_pyarray(py))?;
    }
    Ok(columns)
}

/// The start of a run as a dict: X, Z, θ, the touch height, anchors and the rest's set.
fn start_dict<'py>(py: Python<'py>, s: &StartReport) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("x_m", s.x_m)?;
    d.set_item("z_m", s.z_m)?;
    d.set_item("theta_rad", s.theta_rad)?;
    d.set_item("touch_z_m", s.touch_z_m)?;
    d.set_item("anchors_m", s.anchors_m.clone())?;
    d.set_item("modes", s.modes.iter().map(|&m| MODE_NAMES[m as usize]).collect::<Vec<&str>>())?;
    d.set_item("residual", s.residual)?;
    Ok(d)
}

/// The start the core would use for these parameters (the solved rest for "equilibrium").
#[pyfunction]
fn start_state<'py>(py: Python<'py>, params: &Bound<'py, PyDict>) -> PyResult<Bound<'py, PyDict>> {
    let p = to_params(params)?;
    let mut model = ciliahop_core::system::Model::new(&p);
    let (_, start) = ciliahop_core::contact::start::initial_state(&p, &mut model.law)
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    start_dict(py, &start)
}

/// (a_i, b_i, F_ix, F_iz) per cilium.
type StaticForces = (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>);

/// The printed law's static geometry at rest (all rates zero) at height z and pitch θ, per
/// cilium: the tip offsets a_i, b_i of eq. 4 and the transmitted forces F_ix, F_iz of eq. 6
/// (zero in the air and, with unilateral contact, where eq. 6 pulls).
#[pyfunction]
fn printed_static_forces(params: &Bound<'_, PyDict>, z_m: f64, theta_rad: f64) -> PyResult<StaticForces> {
    let p = to_params(params)?;
    let (sin_theta, cos_theta) = theta_rad.sin_cos();
    let pose = ciliahop_core::model::cilia::Pose {
        x_m: 0.0,
        z_m,
        sin_theta,
        cos_theta,
        vx_m_s: 0.0,
        vz_m_s: 0.0,
        theta_dot_rad_s: 0.0,
    };
    let (mut a, mut b, mut fx, mut fz) = (vec![], vec![], vec![], vec![]);
    for c in &p.cilia {
        let tip = ciliahop_core::model::cilia::tip(c, &pose);
        let f = ciliahop_core::model::cilia::contact_force(c, &pose, &tip);
        let off = tip.pz_m > 0.0 || (p.contact.unilateral && f.fz_n < 0.0);
        a.push(tip.a_m);
        b.push(tip.b_m);
        fx.push(if off { 0.0 } else { f.fx_n });
        fz.push(if off { 0.0 } else { f.fz_n });
    }
    Ok((a, b, fx, fz))
}

/// The cilia of the printed law's geometry at given states, by the core's equations: per state
/// and cilium (arrays of shape (states, n)) the roots, the undeformed tips of eq. 4 (their
/// heights are the p_iz of contact), the deflected lengths h* and angles φ* of eq. 6's
/// equivalent deformation (h and φ in the air) and the deflected tips
/// root − h* (cos(θ+φ*), sin(θ+φ*)). All in m and rad.
#[pyfunction]
fn cilia_geometry<'py>(
    py: Python<'py>,
    params: &Bound<'py, PyDict>,
    x_m: PyReadonlyArray1<'py, f64>,
    z_m: PyReadonlyArray1<'py, f64>,
    theta_rad: PyReadonlyArray1<'py, f64>,
) -> PyResult<Bound<'py, PyDict>> {
    use ciliahop_core::model::cilia;
    let p = to_params(params)?;
    let (x, z, theta) = (x_m.as_slice()?, z_m.as_slice()?, theta_rad.as_slice()?);
    if x.len() != z.len() || x.len() != theta.len() {
        return Err(PyValueError::new_err(format!(
            "x_m, z_m and theta_rad must have one length: {}, {} and {}",
            x.len(),
            z.len(),
            theta.len()
        )));
    }
    let shape = (x.len(), p.cilia.len());
    let mut columns: [Vec<f64>; 8] = Default::default();
    for column in &mut columns {
        column.reserve(shape.0 * shape.1);
    }
    for k in 0..shape.0 {
        let (sin_theta, cos_theta) = ciliahop_core::trig::sin_cos(theta[k]);
        let pose =
            cilia::Pose { x_m: x[k], z_m: z[k], sin_theta, cos_theta, vx_m_s: 0.0, vz_m_s: 0.0, theta_dot_rad_s: 0.0 };
        for c in &p.cilia {
            let root = cilia::root(c, &pose);
            let tip = cilia::tip(c, &pose);
            // In the air the cilium keeps h and φ; on the surface, eq. 6's deformation.
            let (h_star, bend) = if tip.pz_m <= 0.0 { cilia::deflection(c, &tip) } else { (c.length_m, 0.0) };
            let (sin_bend, cos_bend) = ciliahop_core::trig::sin_cos(bend);
            let sin_dir = tip.sin_tilt * cos_bend + tip.cos_tilt * sin_bend;
            let cos_dir = tip.cos_tilt * cos_bend - tip.sin_tilt * sin_bend;
            let values = [
                root.x_m,
                root.z_m,
                pose.x_m + tip.a_m,
                tip.pz_m,
                h_star,
                c.angle_rad + bend,
                root.x_m - h_star * cos_dir,
                root.z_m - h_star * sin_dir,
            ];
            for (column, value) in columns.iter_mut().zip(values) {
                column.push(value);
            }
        }
    }
    let names = [
        "root_x_m",
        "root_z_m",
        "tip_x_m",
        "tip_z_m",
        "h_star_m",
        "phi_star_rad",
        "deflected_tip_x_m",
        "deflected_tip_z_m",
    ];
    let d = PyDict::new(py);
    for (name, column) in names.into_iter().zip(columns) {
        let array = numpy::ndarray::Array2::from_shape_vec(shape, column)
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        d.set_item(name, array.into_pyarray(py))?;
    }
    Ok(d)
}

/// Whether eq. 7 is in use for this `contact.law` and `contact.tip_friction` (the core's
/// `Contact::uses_eq7`, where its μ0·|tanφ| < 1 binds).
#[pyfunction]
fn uses_eq7(law: &str, tip_friction: &str) -> PyResult<bool> {
    let contact = Contact {
        law: choice(
            law,
            "contact.law",
            &[("anchored", ContactLawKind::Anchored), ("printed", ContactLawKind::Printed)],
        )?,
        tip_friction: choice(
            tip_friction,
            "contact.tip_friction",
            &[("isotropic", TipFriction::Isotropic), ("eq7", TipFriction::Eq7)],
        )?,
        ..Contact::anchored()
    };
    Ok(contact.uses_eq7())
}

/// Raise ValueError naming the first invalid field.
#[pyfunction]
fn validate(params: &Bound<'_, PyDict>) -> PyResult<()> {
    to_params(params).map(|_| ())
}

/// Z_G of the law's rest at θ = θ0 with all rates zero (m): the printed law's Σ F_iz = M g,
/// the anchored law's solved quasi-static rest.
#[pyfunction]
fn equilibrium_height(params: &Bound<'_, PyDict>) -> PyResult<f64> {
    let mut p = to_params(params)?;
    p.body.z0 = InitialHeight::Equilibrium;
    let mut model = ciliahop_core::system::Model::new(&p);
    ciliahop_core::contact::start::initial_state(&p, &mut model.law)
        .map(|(_, s)| s.z_m)
        .map_err(|e| PyValueError::new_err(e.to_string()))
}

/// The terrain of a resolved dict at these abscissae: heights (m), the piece boundaries (m),
/// the peaks [[x, z]] and the friction patches' pieces [[x_from, x_to, mu0]] (for plots).
#[pyfunction]
fn terrain_profile<'py>(py: Python<'py>, params: &Bound<'py, PyDict>, x_m: Vec<f64>) -> PyResult<Bound<'py, PyDict>> {
    let surface = to_surface(params)?;
    let d = PyDict::new(py);
    d.set_item("z_m", x_m.iter().map(|&x| surface.height_m(x)).collect::<Vec<f64>>().into_pyarray(py))?;
    let (boundaries, peaks) = match &surface {
        Surface::Flat => (vec![], vec![]),
        Surface::Terrain(t) => (t.boundaries().to_vec(), t.peaks().iter().map(|p| p.to_vec()).collect::<Vec<_>>()),
    };
    d.set_item("boundaries_m", boundaries)?;
    d.set_item("peaks_m", peaks)?;
    Ok(d)
}

/// Names of the shared state columns and of the per-cilium modes, from the core.
#[pyfunction]
fn schema<'py>(py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("state", idx::NAMES.to_vec())?;
    d.set_item("modes", MODE_NAMES.to_vec())?;
    d.set_item("event_kinds", EventKind::NAMES.to_vec())?;
    let figures: Vec<(&str, &str)> = Summary::default()
        .figures()
        .into_iter()
        .map(|(name, f)| (name, if matches!(f, Figure::Count(_)) { "int" } else { "float" }))
        .collect();
    d.set_item("summary", figures)?;
    Ok(d)
}

/// A run's observer on the Python side: `progress(t_s)` about ten times a second of wall time
/// (and Ctrl-C), `on_chunk(columns)` with each full chunk of samples.
struct PyObserver {
    last_report: Instant,
    progress: Option<Py<PyAny>>,
    on_chunk: Option<Py<PyAny>>,
    /// `controller(t_s, observation) -> duty`, and the first exception it raised (the motor
    /// goes off and the run stops at the next progress check).
    controller: Option<Py<PyAny>>,
    controller_error: Option<PyErr>,
    /// A duty an external controller holds through the run, without calling Python.
    held_duty: Option<f64>,
}

impl Observer for PyObserver {
    fn progress(&mut self, t_s: f64) -> bool {
        if self.controller_error.is_some() {
            return false;
        }
        if self.last_report.elapsed() < Duration::from_millis(100) {
            return true;
        }
        self.last_report = Instant::now();
        Python::attach(|py| {
            // Ctrl-C stops the run; what was computed is kept.
            if py.check_signals().is_err() {
                return false;
            }
            match &self.progress {
                Some(cb) => cb.call1(py, (t_s,)).is_ok(),
                None => true,
            }
        })
    }

    fn control(&mut self, t_s: f64, observation: &Observation) -> Option<f64> {
        if self.held_duty.is_some() {
            return self.held_duty;
        }
        let cb = self.controller.as_ref()?;
        if self.controller_error.is_some() {
            return Some(0.0);
        }
        Python::attach(|py| {
            let seen = PyDict::new(py);
            for (name, value) in Observation::NAMES.iter().zip(observation.values()) {
                seen.set_item(*name, value).ok()?;
            }
            match cb.call1(py, (t_s, seen)).and_then(|d| d.extract::<f64>(py)) {
                Ok(d) => Some(d),
                Err(e) => {
                    self.controller_error = Some(e);
                    Some(0.0)
                }
            }
        })
    }

    fn chunk(&mut self, samples: Recording) -> bool {
        let Some(cb) = &self.on_chunk else { return true };
        // A callback that raises stops the run; the caller keeps the exception.
        Python::attach(|py| columns_dict(py, samples).and_then(|d| cb.call1(py, (d,))).is_ok())
    }
}

/// One run with the GIL released; `progress(t_s)` about ten times a second of wall time;
/// with `chunk_samples` > 0, `on_chunk(columns)` with every chunk of that many samples (the
/// last, shorter one is the result's columns).
#[pyfunction]
#[pyo3(signature = (params, duration_s, rate_hz, record_forces = false, progress = None, *, keep_samples = true, record_accelerations = false, chunk_samples = 0, on_chunk = None, initial_state = None, stop_at_rotor_angle_rad = None, controller = None, held_duty = None))]
#[allow(clippy::too_many_arguments)]
fn simulate<'py>(
    py: Python<'py>,
    params: &Bound<'py, PyDict>,
    duration_s: f64,
    rate_hz: f64,
    record_forces: bool,
    progress: Option<Py<PyAny>>,
    keep_samples: bool,
    record_accelerations: bool,
    chunk_samples: usize,
    on_chunk: Option<Py<PyAny>>,
    initial_state: Option<Bound<'py, PyDict>>,
    stop_at_rotor_angle_rad: Option<f64>,
    controller: Option<Py<PyAny>>,
    held_duty: Option<f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let mut p = to_params(params)?;
    if controller.is_some() || held_duty.is_some() {
        p.control.kind = ControlKind::External;
    }
    let mut options = run_options(duration_s, rate_hz, keep_samples, record_forces, record_accelerations)?;
    options.chunk_samples = if on_chunk.is_some() { chunk_samples } else { 0 };
    options.stop_at_rotor_angle_rad = stop_at_rotor_angle_rad.filter(|a| a.is_finite());
    let state = initial_state.as_ref().map(state_from_dict).transpose()?;
    let mut observer =
        PyObserver { last_report: Instant::now(), progress, on_chunk, controller, controller_error: None, held_duty };
    let run = py.detach(|| match &state {
        Some(s) => ciliahop_core::simulate_from(&p, &options, s, &mut observer),
        None => ciliahop_core::simulate(&p, &options, &mut observer),
    });
    if let Some(e) = observer.controller_error {
        return Err(e);
    }
    to_python(py, run)
}

/// Raised by `cancel`: every run in progress sees it at its next progress check and stops.
static CANCEL_GENERATION: AtomicU64 = AtomicU64::new(0);

/// Stop every batch run now in progress, in any thread (they end as "Interrupted").
#[pyfunction]
fn cancel() {
    CANCEL_GENERATION.fetch_add(1, Ordering::SeqCst);
}

/// A batch run's observer: stops on Ctrl-C (the flag), `cancel` or its wall-time budget, and
/// holds its duty (`ControlKind::External`) when it has one.
struct BatchObserver<'a> {
    stop: &'a AtomicBool,
    generation: u64,
    started: Instant,
    budget: Option<Duration>,
    over_budget: bool,
    held_duty: Option<f64>,
}

impl Observer for BatchObserver<'_> {
    fn progress(&mut self, _t_s: f64) -> bool {
        if self.stop.load(Ordering::Relaxed) || CANCEL_GENERATION.load(Ordering::Relaxed) != self.generation {
            return false;
        }
        self.over_budget = self.budget.is_some_and(|b| self.started.elapsed() > b);
        !self.over_budget
    }

    fn control(&mut self, _t_s: f64, _observation: &Observation) -> Option<f64> {
        self.held_duty
    }
}

/// One run of a batch: its parameters, the state it goes on from (None: the start) and the duty
/// its external controller holds (None: the parameters' own controller).
struct BatchRun {
    params: Params,
    state: Option<HybridState>,
    held_duty: Option<f64>,
}

/// The runs of a batch on the rayon pool, from a helper thread, while this thread checks for
/// signals every 50 ms of wall time (Ctrl-C stops every run and raises KeyboardInterrupt). A run
/// longer than `max_wall_s` stops as interrupted; the flag beside it says so.
fn batch_interruptible(
    py: Python<'_>,
    all: &[BatchRun],
    options: &RunOptions,
    max_wall_s: Option<f64>,
) -> PyResult<Vec<(Run, bool)>> {
    let generation = CANCEL_GENERATION.load(Ordering::SeqCst);
    let budget = max_wall_s.filter(|s| s.is_finite() && *s > 0.0).map(Duration::from_secs_f64);
    let stop = AtomicBool::new(false);
    let mut signal: PyResult<()> = Ok(());
    let joined = std::thread::scope(|scope| {
        let (tx, rx) = channel::<()>();
        let stop = &stop;
        let handle = scope.spawn(move || {
            // One task per run, as in the core's simulate_batch (crates/ciliahop-core/src/batch.rs).
            let runs: Vec<(Run, bool)> = all
                .par_iter()
                .with_max_len(1)
                .map(|run| {
                    let mut observer = BatchObserver {
                        stop,
                        generation,
                        started: Instant::now(),
                        budget,
                        over_budget: false,
                        held_duty: run.held_duty,
                    };
                    let out = match &run.state {
                        Some(s) => ciliahop_core::simulate_from(&run.params, options, s, &mut observer),
                        None => ciliahop_core::simulate(&run.params, options, &mut observer),
                    };
                    (out, observer.over_budget)
                })
                .collect();
            let _ = tx.send(());
            runs
        });
        let signal = &mut signal;
        py.detach(move || {
            while let Err(RecvTimeoutError::Timeout) = rx.recv_timeout(Duration::from_millis(50)) {
                if signal.is_ok() {
                    *signal = Python::attach(|py| py.check_signals());
                    if signal.is_err() {
                        stop.store(true, Ordering::Relaxed);
                    }
                }
            }
            handle.join()
        })
    });
    signal?;
    joined.map_err(|_| PyRuntimeError::new_err("a run of the batch panicked"))
}

/// Many runs in parallel on the rayon pool, GIL released; Ctrl-C raises KeyboardInterrupt.
/// `max_wall_s` bounds each run's wall time: a run over it fails with kind "WallTimeBudget".
/// `initial_states[i]` (a state dict, or None for the start) is the state run i goes on from;
/// `held_duties[i]` (a duty in [−1, 1], or None) replaces run i's controller by an external one
/// that holds it, as `simulate` with `controller = lambda t, o: duty`.
#[pyfunction]
#[pyo3(signature = (params_list, duration_s, rate_hz, record_forces = false, *, keep_samples = true, record_accelerations = false, max_wall_s = None, initial_states = None, held_duties = None))]
#[allow(clippy::too_many_arguments)]
fn simulate_batch<'py>(
    py: Python<'py>,
    params_list: &Bound<'py, PyList>,
    duration_s: f64,
    rate_hz: f64,
    record_forces: bool,
    keep_samples: bool,
    record_accelerations: bool,
    max_wall_s: Option<f64>,
    initial_states: Option<Vec<Option<Bound<'py, PyDict>>>>,
    held_duties: Option<Vec<Option<f64>>>,
) -> PyResult<Vec<Bound<'py, PyDict>>> {
    let n = params_list.len();
    for (name, len) in
        [("initial_states", initial_states.as_ref().map(Vec::len)), ("held_duties", held_duties.as_ref().map(Vec::len))]
    {
        if let Some(len) = len.filter(|&len| len != n) {
            return Err(PyValueError::new_err(format!("{name} has {len} entries for {n} runs")));
        }
    }
    let all: Vec<BatchRun> = params_list
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let d = p
                .downcast_into::<PyDict>()
                .map_err(|_| PyTypeError::new_err(format!("params_list[{i}] must be a dict")))?;
            let mut params = to_params(&d).map_err(|e| PyValueError::new_err(format!("params_list[{i}]: {e}")))?;
            let state = match initial_states.as_ref().and_then(|s| s[i].as_ref()) {
                Some(s) => {
                    Some(state_from_dict(s).map_err(|e| PyValueError::new_err(format!("initial_states[{i}]: {e}")))?)
                }
                None => None,
            };
            let held_duty = held_duties.as_ref().and_then(|d| d[i]);
            if held_duty.is_some() {
                params.control.kind = ControlKind::External;
            }
            Ok(BatchRun { params, state, held_duty })
        })
        .collect::<PyResult<_>>()?;
    let options = run_options(duration_s, rate_hz, keep_samples, record_forces, record_accelerations)?;
    let runs = batch_interruptible(py, &all, &options, max_wall_s)?;
    runs.into_iter()
        .map(|(run, over_budget)| {
            let out = to_python(py, run)?;
            if over_budget {
                if let Some(err) = out.get_item("error")?.and_then(|e| e.downcast_into::<PyDict>().ok()) {
                    let t_s: f64 = err.get_item("time_s")?.map_or(Ok(f64::NAN), |t| t.extract())?;
                    err.set_item("kind", "WallTimeBudget")?;
                    let budget = max_wall_s.unwrap_or(f64::NAN);
                    err.set_item("message", format!("wall-time budget of {budget} s reached at t = {t_s:.9} s"))?;
                }
            }
            Ok(out)
        })
        .collect()
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_function(wrap_pyfunction!(validate, m)?)?;
    m.add_function(wrap_pyfunction!(equilibrium_height, m)?)?;
    m.add_function(wrap_pyfunction!(terrain_profile, m)?)?;
    m.add_function(wrap_pyfunction!(start_state, m)?)?;
    m.add_function(wrap_pyfunction!(printed_static_forces, m)?)?;
    m.add_function(wrap_pyfunction!(cilia_geometry, m)?)?;
    m.add_function(wrap_pyfunction!(uses_eq7, m)?)?;
    m.add_function(wrap_pyfunction!(schema, m)?)?;
    m.add_function(wrap_pyfunction!(config_keys, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(simulate_batch, m)?)?;
    m.add_function(wrap_pyfunction!(cancel, m)?)?;
    Ok(())
}
