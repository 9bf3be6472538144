//! `dfem._core`: the Python face of dfem-core. Thin on purpose: argument
//! checking and conversion to and from numpy arrays; all physics is in the core.

use dfem_core::config::{Config, Effects, NarrowPhase};
use dfem_core::contact::OBSTACLE_BIT;
use dfem_core::element::ElementLaw;
use dfem_core::energy::Energies;
use dfem_core::error::{InputError, SimError};
use dfem_core::load::{BodyLoad, NodeConstraint, Schedule, paper_shake_schedule};
use dfem_core::material::{Interaction, Material};
use dfem_core::math::Vec2;
use dfem_core::model::{BodyDesc, Model, ModelDesc};
use dfem_core::obstacle::Obstacle;
use numpy::ndarray::Array2;
use numpy::{PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::create_exception;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};

create_exception!(dfem._core, SimulationError, PyRuntimeError, "A run failure: attributes kind, step, time, element, body, node, quantity, value, limit.");

fn input_err(e: InputError) -> PyErr {
    PyValueError::new_err(e.message)
}

fn sim_err(py: Python<'_>, e: SimError) -> PyErr {
    let err = SimulationError::new_err(e.to_string());
    let v = err.value(py);
    let _ = v.setattr("kind", e.kind.name());
    let _ = v.setattr("step", e.step);
    let _ = v.setattr("time", e.time);
    let _ = v.setattr("element", e.element);
    let _ = v.setattr("body", e.body);
    let _ = v.setattr("node", e.node);
    let _ = v.setattr("quantity", e.quantity);
    let _ = v.setattr("value", e.value);
    let _ = v.setattr("limit", e.limit);
    err
}

/// A non-negative index from Python (negative values are refused with the range).
fn index(value: i64, name: &str, n: usize) -> PyResult<usize> {
    if value < 0 || value as u64 >= n as u64 {
        return Err(PyValueError::new_err(format!("{name} = {value}: must be in [0, {n})")));
    }
    Ok(value as usize)
}

/// `obj` as a numpy array via `numpy.asarray`, with its dtype kind and shape.
fn as_array<'py>(py: Python<'py>, obj: &Bound<'py, PyAny>, name: &str) -> PyResult<(Bound<'py, PyAny>, String, Vec<usize>)> {
    let np = py.import("numpy")?;
    let arr = np.call_method1("asarray", (obj,)).map_err(|_| PyValueError::new_err(format!("{name}: cannot be read as an array")))?;
    let kind: String = arr.getattr("dtype")?.getattr("kind")?.extract()?;
    let shape: Vec<usize> = arr.getattr("shape")?.extract()?;
    Ok((arr, kind, shape))
}

/// A real (n, cols) array as float64 rows; ints and bools are accepted, other dtypes refused.
fn real_rows(py: Python<'_>, obj: &Bound<'_, PyAny>, name: &str, cols: usize) -> PyResult<Vec<Vec2>> {
    let (arr, kind, shape) = as_array(py, obj, name)?;
    if !matches!(kind.as_str(), "f" | "i" | "u") {
        return Err(PyValueError::new_err(format!("{name}: dtype kind '{kind}' is not allowed; expected a real (float or integer) array of shape (n, {cols})")));
    }
    if shape.len() != 2 || shape[1] != cols {
        return Err(PyValueError::new_err(format!("{name}: shape {shape:?} is not allowed; expected (n, {cols})")));
    }
    let arr = arr.call_method1("astype", ("float64",))?;
    let a: PyReadonlyArray2<f64> = arr.extract()?;
    let a = a.as_array();
    let rows: Vec<Vec2> = (0..shape[0]).map(|i| Vec2::new(a[(i, 0)], a[(i, 1)])).collect();
    if let Some(i) = rows.iter().position(|p| !(p.x.is_finite() && p.y.is_finite())) {
        return Err(PyValueError::new_err(format!("{name}[{i}] = ({}, {}): must be finite", rows[i].x, rows[i].y)));
    }
    Ok(rows)
}

/// A real 1-D array as float64 (finite).
fn real_vector(py: Python<'_>, obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec<f64>> {
    let (arr, kind, shape) = as_array(py, obj, name)?;
    if !matches!(kind.as_str(), "f" | "i" | "u") || shape.len() != 1 {
        return Err(PyValueError::new_err(format!("{name}: dtype kind '{kind}', shape {shape:?}; expected a real 1-D array")));
    }
    let arr = arr.call_method1("astype", ("float64",))?;
    let a: PyReadonlyArray1<f64> = arr.extract()?;
    let v: Vec<f64> = a.as_array().to_vec();
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(PyValueError::new_err(format!("{name}[{i}] = {}: must be finite", v[i])));
    }
    Ok(v)
}

/// An integer (n, cols) array of non-negative indices.
fn index_rows(py: Python<'_>, obj: &Bound<'_, PyAny>, name: &str, cols: usize) -> PyResult<Vec<Vec<usize>>> {
    let (arr, kind, shape) = as_array(py, obj, name)?;
    if shape.len() == 1 && shape[0] == 0 {
        return Ok(vec![]);
    }
    if !matches!(kind.as_str(), "i" | "u") {
        return Err(PyValueError::new_err(format!("{name}: dtype kind '{kind}' is not allowed; expected an integer array of shape (n, {cols})")));
    }
    if shape.len() != 2 || shape[1] != cols {
        return Err(PyValueError::new_err(format!("{name}: shape {shape:?} is not allowed; expected (n, {cols})")));
    }
    if kind == "u" && shape[0] > 0 && arr.call_method0("max")?.extract::<u64>()? > i64::MAX as u64 {
        return Err(PyValueError::new_err(format!("{name}: an index exceeds 2^63 - 1")));
    }
    let arr = arr.call_method1("astype", ("int64",))?;
    let a: PyReadonlyArray2<i64> = arr.extract()?;
    let a = a.as_array();
    let mut out = Vec::with_capacity(shape[0]);
    for i in 0..shape[0] {
        let mut row = Vec::with_capacity(cols);
        for k in 0..cols {
            let v = a[(i, k)];
            if v < 0 {
                return Err(PyValueError::new_err(format!("{name}[{i}][{k}] = {v}: indices must be >= 0")));
            }
            row.push(v as usize);
        }
        out.push(row);
    }
    Ok(out)
}

/// An integer 1-D array of non-negative indices of length `n` (or `None`: zeros).
fn index_vector(py: Python<'_>, obj: Option<&Bound<'_, PyAny>>, name: &str, n: usize) -> PyResult<Vec<usize>> {
    let Some(obj) = obj else { return Ok(vec![0; n]) };
    let (arr, kind, shape) = as_array(py, obj, name)?;
    if shape != [n] || !(matches!(kind.as_str(), "i" | "u") || n == 0) {
        return Err(PyValueError::new_err(format!("{name}: dtype kind '{kind}', shape {shape:?}; expected an integer array of shape ({n},)")));
    }
    let arr = arr.call_method1("astype", ("int64",))?;
    let a: PyReadonlyArray1<i64> = arr.extract()?;
    a.as_array()
        .iter()
        .enumerate()
        .map(|(i, &v)| if v < 0 { Err(PyValueError::new_err(format!("{name}[{i}] = {v}: must be >= 0"))) } else { Ok(v as usize) })
        .collect()
}

/// A boolean 1-D array of length `n` (or `None`: all `default`).
fn flag_vector(py: Python<'_>, obj: Option<&Bound<'_, PyAny>>, name: &str, n: usize, default: bool) -> PyResult<Vec<bool>> {
    let Some(obj) = obj else { return Ok(vec![default; n]) };
    let (arr, kind, shape) = as_array(py, obj, name)?;
    if shape != [n] || !matches!(kind.as_str(), "b" | "i" | "u") {
        return Err(PyValueError::new_err(format!("{name}: dtype kind '{kind}', shape {shape:?}; expected a boolean array of shape ({n},)")));
    }
    let arr = arr.call_method1("astype", ("bool",))?;
    let a: PyReadonlyArray1<bool> = arr.extract()?;
    Ok(a.as_array().to_vec())
}

const CONFIG_KEYS: &[&str] = &[
    "thickness",
    "dt_safety",
    "dt",
    "dt_force",
    "contact_resolution",
    "dt_update_interval",
    "dt_floor_fraction",
    "dt_min",
    "penalty_scale",
    "tangential_stiffness_ratio",
    "skin",
    "max_penetration_fraction",
    "min_jacobian",
    "max_speed_fraction",
    "bulk_viscosity_linear",
    "bulk_viscosity_quadratic",
    "hourglass_coefficient",
    "hourglass_damping",
    "ledger_interval",
    "history_limit",
    "max_energy_error",
    "local_damping",
    "narrow_phase",
    "element_law",
    "threads",
    "friction",
    "contact_damping",
    "bulk_viscosity",
    "hourglass",
    "gravity",
    "energy_ledger",
];

/// Builds a [`Config`] from a flat dict (effects as boolean keys); unknown keys are errors.
fn config_from(d: Option<&Bound<'_, PyDict>>) -> PyResult<Config> {
    let mut c = Config::default();
    let Some(d) = d else { return Ok(c) };
    for (k, v) in d.iter() {
        let key: String = k.extract().map_err(|_| PyValueError::new_err("config keys must be strings"))?;
        let bad = |what: &str| PyValueError::new_err(format!("config.{key} = {v}: must be {what}"));
        let is_bool = v.is_instance_of::<pyo3::types::PyBool>();
        let f = || if is_bool { Err(bad("a number")) } else { v.extract::<f64>().map_err(|_| bad("a number")) };
        let b = || if is_bool { Ok(v.extract::<bool>()?) } else { Err(bad("a boolean")) };
        let u = || if is_bool { Err(bad("a non-negative integer")) } else { v.extract::<u32>().map_err(|_| bad("a non-negative integer")) };
        match key.as_str() {
            "thickness" => c.thickness = f()?,
            "dt_safety" => c.dt_safety = f()?,
            "dt" => c.dt_fixed = if v.is_none() { None } else { Some(f()?) },
            "dt_force" => c.dt_force = b()?,
            "contact_resolution" => c.contact_resolution = f()?,
            "dt_update_interval" => c.dt_update_interval = u()?,
            "dt_floor_fraction" => c.dt_floor_fraction = f()?,
            "dt_min" => c.dt_min = f()?,
            "penalty_scale" => c.penalty_scale = f()?,
            "tangential_stiffness_ratio" => c.tangential_stiffness_ratio = f()?,
            "skin" => c.skin = if v.is_none() { None } else { Some(f()?) },
            "max_penetration_fraction" => c.max_penetration_fraction = f()?,
            "min_jacobian" => c.min_jacobian = f()?,
            "max_speed_fraction" => c.max_speed_fraction = f()?,
            "bulk_viscosity_linear" => c.bulk_viscosity_linear = f()?,
            "bulk_viscosity_quadratic" => c.bulk_viscosity_quadratic = f()?,
            "hourglass_coefficient" => c.hourglass_coefficient = f()?,
            "hourglass_damping" => c.hourglass_damping = f()?,
            "ledger_interval" => c.ledger_interval = u()?,
            "history_limit" => c.history_limit = u()?,
            "max_energy_error" => c.max_energy_error = f()?,
            "local_damping" => c.local_damping = f()?,
            "threads" => c.threads = u()? as usize,
            "narrow_phase" => {
                let allowed = "'sat', 'node_to_face', 'slab' or 'parry'";
                c.narrow_phase = match v.extract::<String>().map_err(|_| bad(allowed))?.as_str() {
                    "sat" => NarrowPhase::Sat,
                    "slab" => NarrowPhase::Slab,
                    "node_to_face" => NarrowPhase::NodeToFace,
                    "parry" => NarrowPhase::Parry,
                    _ => return Err(bad(allowed)),
                }
            }
            "element_law" => {
                c.element_law = match v.extract::<String>().map_err(|_| bad("'svk' or 'corotational'"))?.as_str() {
                    "svk" => ElementLaw::StVenantKirchhoff,
                    "corotational" => ElementLaw::Corotational,
                    _ => return Err(bad("'svk' or 'corotational'")),
                }
            }
            "friction" => c.effects.friction = b()?,
            "contact_damping" => c.effects.contact_damping = b()?,
            "bulk_viscosity" => c.effects.bulk_viscosity = b()?,
            "hourglass" => c.effects.hourglass = b()?,
            "gravity" => c.effects.gravity = b()?,
            "energy_ledger" => c.effects.energy_ledger = b()?,
            _ => {
                return Err(PyValueError::new_err(format!("config.{key}: unknown key; allowed keys are {}", CONFIG_KEYS.join(", "))));
            }
        }
    }
    Ok(c)
}

fn effects_dict<'py>(py: Python<'py>, e: &Effects) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("friction", e.friction)?;
    d.set_item("contact_damping", e.contact_damping)?;
    d.set_item("bulk_viscosity", e.bulk_viscosity)?;
    d.set_item("hourglass", e.hourglass)?;
    d.set_item("gravity", e.gravity)?;
    d.set_item("energy_ledger", e.energy_ledger)?;
    Ok(d)
}

fn rows_to_py<'py>(py: Python<'py>, rows: &[Vec2]) -> Bound<'py, PyArray2<f64>> {
    let mut a = Array2::<f64>::zeros((rows.len(), 2));
    for (i, p) in rows.iter().enumerate() {
        a[(i, 0)] = p.x;
        a[(i, 1)] = p.y;
    }
    PyArray2::from_owned_array(py, a)
}

fn energies_dict<'py>(py: Python<'py>, e: &Energies) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (name, value) in Energies::NAMES.iter().zip(e.to_array()) {
        d.set_item(*name, value)?;
    }
    d.set_item("total", e.total())?;
    Ok(d)
}

/// An explicit simulation of elastic grains (triangles) and projectile (quads) in
/// contact, in 2D plane strain, SI units (see `dfem-core`).
#[pyclass(module = "dfem._core")]
struct Simulation {
    inner: dfem_core::solver::Simulation,
}

impl Simulation {
    fn obstacle_common(&mut self, mut o: Obstacle, friction: Option<f64>, restitution: Option<f64>) -> PyResult<usize> {
        if friction.is_some() || restitution.is_some() {
            let d = Interaction::default();
            o.interaction = Some(Interaction { friction: friction.unwrap_or(d.friction), restitution: restitution.unwrap_or(d.restitution) });
        }
        self.inner.add_obstacle(o).map_err(input_err)
    }

    /// Runs the steps `remaining` asks for, with the GIL released, in chunks of at
    /// most `every` steps, calling `progress(step, time, dt)` after each chunk; Ctrl-C
    /// is checked between sub-chunks sized to about [`SIGNAL_CHECK_SECONDS`] of wall
    /// time, so a long `step(n)` stops promptly whatever `every` is. The steps taken
    /// do not depend on the chunking (results are bitwise the same).
    fn run_chunks(
        slf: &mut PyRefMut<'_, Self>,
        py: Python<'_>,
        progress: Option<&Bound<'_, PyAny>>,
        every: u64,
        mut remaining: impl FnMut(&dfem_core::solver::Simulation) -> u64,
    ) -> PyResult<()> {
        let every = every.max(1);
        // Steps per signal check, adapted to the measured wall time per step.
        let mut burst: u64 = 1;
        loop {
            let n = remaining(&slf.inner).min(every);
            if n == 0 {
                return Ok(());
            }
            let mut done = 0;
            while done < n {
                let k = burst.min(n - done);
                let inner = &mut slf.inner;
                let clock = std::time::Instant::now();
                py.detach(|| inner.step(k)).map_err(|e| sim_err(py, e))?;
                let wall = clock.elapsed().as_secs_f64();
                done += k;
                py.check_signals()?;
                let per_step = wall / k as f64;
                burst = if per_step > 0.0 { ((SIGNAL_CHECK_SECONDS / per_step) as u64).clamp(1, burst.saturating_mul(4)) } else { burst.saturating_mul(4) };
            }
            if let Some(p) = progress {
                p.call1((slf.inner.step_count(), slf.inner.time(), slf.inner.dt()))?;
            }
        }
    }
}

/// Wall time between two checks for Ctrl-C during a run, s.
const SIGNAL_CHECK_SECONDS: f64 = 0.05;

#[pymethods]
impl Simulation {
    /// Builds and validates a model.
    ///
    /// nodes: (n, 2) m; triangles: (t, 3) node indices (counter-clockwise);
    /// quads: (q, 4) node indices; triangle_body, quad_body: body of each element;
    /// body_material: (b,) material of each body; body_rigid, body_contact: (b,) flags;
    /// disk_radius: (b,) m, the radius of each body that is a disk grain (0 for others; a
    /// disk is a rigid body of one triangle inscribed in its circle);
    /// materials: (m, 3) rows of (density kg/m³, Young's modulus Pa, Poisson's ratio);
    /// interactions: rows (material a, material b, friction, restitution), material index
    /// m meaning rigid obstacles; friction, restitution: defaults for every other pair;
    /// config: flat dict of options and effects (see `dfem.simulation.CONFIG_KEYS`).
    #[new]
    #[pyo3(signature = (nodes, materials, body_material, triangles=None, triangle_body=None, quads=None, quad_body=None, body_rigid=None, body_contact=None, interactions=None, friction=0.84, restitution=0.5, config=None, disk_radius=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        nodes: &Bound<'_, PyAny>,
        materials: &Bound<'_, PyAny>,
        body_material: &Bound<'_, PyAny>,
        triangles: Option<&Bound<'_, PyAny>>,
        triangle_body: Option<&Bound<'_, PyAny>>,
        quads: Option<&Bound<'_, PyAny>>,
        quad_body: Option<&Bound<'_, PyAny>>,
        body_rigid: Option<&Bound<'_, PyAny>>,
        body_contact: Option<&Bound<'_, PyAny>>,
        interactions: Option<&Bound<'_, PyAny>>,
        friction: f64,
        restitution: f64,
        config: Option<&Bound<'_, PyDict>>,
        disk_radius: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let config = config_from(config)?;
        let nodes = real_rows(py, nodes, "nodes", 2)?;
        let (marr, kind, shape) = as_array(py, materials, "materials")?;
        if !matches!(kind.as_str(), "f" | "i" | "u") || shape.len() != 2 || shape[1] != 3 {
            return Err(PyValueError::new_err(format!(
                "materials: dtype kind '{kind}', shape {shape:?}; expected a real array of shape (m, 3): density, youngs_modulus, poisson_ratio"
            )));
        }
        let m: PyReadonlyArray2<f64> = marr.call_method1("astype", ("float64",))?.extract()?;
        let m = m.as_array();
        let materials: Vec<Material> =
            (0..shape[0]).map(|i| Material { density: m[(i, 0)], youngs_modulus: m[(i, 1)], poisson_ratio: m[(i, 2)] }).collect();
        let (barr, kind, bshape) = as_array(py, body_material, "body_material")?;
        if !matches!(kind.as_str(), "i" | "u") || bshape.len() != 1 {
            return Err(PyValueError::new_err(format!("body_material: dtype kind '{kind}', shape {bshape:?}; expected an integer array of shape (b,)")));
        }
        let nb = bshape[0];
        let body_material = index_vector(py, Some(&barr), "body_material", nb)?;
        let rigid = flag_vector(py, body_rigid, "body_rigid", nb, false)?;
        let contact = flag_vector(py, body_contact, "body_contact", nb, true)?;
        let disk_radius = match disk_radius {
            Some(r) => {
                let r = real_vector(py, r, "disk_radius")?;
                if r.len() != nb {
                    return Err(PyValueError::new_err(format!("disk_radius: {} entries; expected one per body ({nb})", r.len())));
                }
                r
            }
            None => vec![],
        };
        let tris = match triangles {
            Some(t) => index_rows(py, t, "triangles", 3)?,
            None => vec![],
        };
        let qs = match quads {
            Some(q) => index_rows(py, q, "quads", 4)?,
            None => vec![],
        };
        let triangle_body = index_vector(py, triangle_body, "triangle_body", tris.len())?;
        let quad_body = index_vector(py, quad_body, "quad_body", qs.len())?;
        let default = Interaction { friction, restitution };
        default.validate("friction/restitution").map_err(input_err)?;
        let mut pairs = vec![];
        if let Some(it) = interactions {
            let (arr, kind, shape) = as_array(py, it, "interactions")?;
            if !(shape.len() == 2 && shape[1] == 4 || shape == [0]) || !matches!(kind.as_str(), "f" | "i" | "u") {
                return Err(PyValueError::new_err(format!(
                    "interactions: dtype kind '{kind}', shape {shape:?}; expected rows (material_a, material_b, friction, restitution)"
                )));
            }
            if shape.len() == 2 {
                let a: PyReadonlyArray2<f64> = arr.call_method1("astype", ("float64",))?.extract()?;
                let a = a.as_array();
                for i in 0..shape[0] {
                    let (ma, mb) = (a[(i, 0)], a[(i, 1)]);
                    if ma < 0.0 || mb < 0.0 || ma.fract() != 0.0 || mb.fract() != 0.0 {
                        return Err(PyValueError::new_err(format!("interactions[{i}]: material indices must be non-negative integers")));
                    }
                    let key = (ma.min(mb) as usize, ma.max(mb) as usize);
                    if let Some(j) = pairs.iter().position(|&(x, y, _): &(usize, usize, Interaction)| (x.min(y), x.max(y)) == key) {
                        return Err(PyValueError::new_err(format!(
                            "interactions[{i}]: materials ({}, {}) are already given by row {j}; each pair once",
                            key.0, key.1
                        )));
                    }
                    pairs.push((ma as usize, mb as usize, Interaction { friction: a[(i, 2)], restitution: a[(i, 3)] }));
                }
            }
        }
        let desc = ModelDesc {
            nodes,
            triangles: tris.iter().map(|r| [r[0], r[1], r[2]]).collect(),
            triangle_body,
            quads: qs.iter().map(|r| [r[0], r[1], r[2], r[3]]).collect(),
            quad_body,
            bodies: (0..nb).map(|b| BodyDesc { material: body_material[b], rigid: rigid[b], contact: contact[b] }).collect(),
            materials,
            default_interaction: Some(default),
            pair_interactions: pairs,
            disk_radius,
        };
        let model = py.detach(|| Model::new(&desc, &config)).map_err(input_err)?;
        let inner = dfem_core::solver::Simulation::new(model, config).map_err(input_err)?;
        Ok(Simulation { inner })
    }

    /// Adds a fixed half-plane obstacle through `point` (m) whose free side is along `normal`; returns its index.
    #[pyo3(signature = (name, point, normal, friction=None, restitution=None))]
    fn add_half_plane(&mut self, name: &str, point: (f64, f64), normal: (f64, f64), friction: Option<f64>, restitution: Option<f64>) -> PyResult<usize> {
        let o = Obstacle::half_plane(name, Vec2::new(point.0, point.1), Vec2::new(normal.0, normal.1)).map_err(input_err)?;
        self.obstacle_common(o, friction, restitution)
    }

    /// Adds a convex polygon obstacle (3 or 4 counter-clockwise vertices, m); returns its index.
    #[pyo3(signature = (name, vertices, friction=None, restitution=None))]
    fn add_polygon(&mut self, py: Python<'_>, name: &str, vertices: &Bound<'_, PyAny>, friction: Option<f64>, restitution: Option<f64>) -> PyResult<usize> {
        let v = real_rows(py, vertices, "vertices", 2)?;
        let o = Obstacle::polygon(name, &v).map_err(input_err)?;
        self.obstacle_common(o, friction, restitution)
    }

    /// Adds an axis-aligned box obstacle from `lower` to `upper` (m); returns its index.
    #[pyo3(signature = (name, lower, upper, friction=None, restitution=None))]
    fn add_box(&mut self, name: &str, lower: (f64, f64), upper: (f64, f64), friction: Option<f64>, restitution: Option<f64>) -> PyResult<usize> {
        let o = Obstacle::rectangle(name, Vec2::new(lower.0, lower.1), Vec2::new(upper.0, upper.1)).map_err(input_err)?;
        self.obstacle_common(o, friction, restitution)
    }

    /// Prescribes the velocity of obstacle `index` as a piecewise-linear table: times (k,) s, velocities (k, 2) m/s.
    fn set_obstacle_velocity(&mut self, py: Python<'_>, index: i64, times: &Bound<'_, PyAny>, velocities: &Bound<'_, PyAny>) -> PyResult<()> {
        let t = real_vector(py, times, "times")?;
        let v = real_rows(py, velocities, "velocities", 2)?;
        let s = Schedule::new("obstacle velocity", t, v).map_err(input_err)?;
        let i = self::index(index, "obstacle index", self.inner.obstacles().len())?;
        self.inner.set_obstacle_velocity(i, s).map_err(input_err)
    }

    /// Sets gravity as a piecewise-linear table: times (k,) s, accelerations (k, 2) m/s² (constant outside).
    fn set_gravity(&mut self, py: Python<'_>, times: &Bound<'_, PyAny>, accelerations: &Bound<'_, PyAny>) -> PyResult<()> {
        let t = real_vector(py, times, "times")?;
        let a = real_rows(py, accelerations, "accelerations", 2)?;
        self.inner.set_gravity(Schedule::new("gravity", t, a).map_err(input_err)?);
        Ok(())
    }

    /// Adds a uniform acceleration (m/s²) on every node of `body` during [start, end) s.
    fn add_body_load(&mut self, body: i64, acceleration: (f64, f64), start: f64, end: f64) -> PyResult<()> {
        let body = index(body, "body_load.body", self.inner.model().bodies.len())? as u32;
        self.inner.add_body_load(BodyLoad { body, acceleration: Vec2::new(acceleration.0, acceleration.1), start, end }).map_err(input_err)
    }

    /// Prescribes the x and/or y velocity (m/s) of a node.
    #[pyo3(signature = (node, fix_x, fix_y, velocity=(0.0, 0.0)))]
    fn add_constraint(&mut self, node: i64, fix_x: bool, fix_y: bool, velocity: (f64, f64)) -> PyResult<()> {
        let node = index(node, "constraint.node", self.inner.positions().len())? as u32;
        self.inner.add_constraint(NodeConstraint { node, fix_x, fix_y, velocity: Vec2::new(velocity.0, velocity.1) }).map_err(input_err)
    }

    /// Starts the run's clock at `t` (s) instead of zero; only before the first step.
    fn set_start_time(&mut self, t: f64) -> PyResult<()> {
        self.inner.set_start_time(t).map_err(input_err)
    }

    /// Gives `body` a rigid motion: centroid velocity (m/s) and spin `omega` (rad/s, counter-clockwise).
    #[pyo3(signature = (body, velocity, omega=0.0))]
    fn set_body_velocity(&mut self, body: i64, velocity: (f64, f64), omega: f64) -> PyResult<()> {
        let body = index(body, "body", self.inner.model().bodies.len())?;
        self.inner.set_body_velocity(body, Vec2::new(velocity.0, velocity.1), omega).map_err(input_err)
    }

    /// Makes each body rigid or deformable as `body_rigid` (b,) says, from the next step
    /// on, keeping its motion (a body made rigid takes the best-fitting rigid motion and
    /// loses its strain; contact history is kept; the stable step is re-estimated).
    fn set_body_rigid(&mut self, py: Python<'_>, body_rigid: &Bound<'_, PyAny>) -> PyResult<()> {
        let nb = self.inner.model().bodies.len();
        let want = flag_vector(py, Some(body_rigid), "body_rigid", nb, false)?;
        let (on, off): (Vec<usize>, Vec<usize>) = (0..nb).partition(|&b| want[b]);
        self.inner.set_rigid(&off, false).map_err(input_err)?;
        self.inner.set_rigid(&on, true).map_err(input_err)
    }

    /// Sets the contact resolution (steps per contact duration, 0 = off) from now on;
    /// the step is re-estimated.
    fn set_contact_resolution(&mut self, steps: f64) -> PyResult<()> {
        self.inner.set_contact_resolution(steps).map_err(input_err)
    }

    /// Sets the contact penalty (`penalty_scale`, stiffness over 0.1 E thickness) from now
    /// on; contacts keep their overlaps, the ledger books the change of their stored energy
    /// as external work, and the step is re-estimated.
    fn set_penalty_scale(&mut self, scale: f64) -> PyResult<()> {
        self.inner.set_penalty_scale(scale).map_err(input_err)
    }

    /// Whether each body is rigid now (b,).
    #[getter]
    fn body_rigid<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        PyArray1::from_vec(py, self.inner.rigid_flags())
    }

    /// Overwrites node positions (n, 2) m of deformable bodies.
    fn set_positions(&mut self, py: Python<'_>, positions: &Bound<'_, PyAny>) -> PyResult<()> {
        let x = real_rows(py, positions, "positions", 2)?;
        self.inner.set_positions(&x).map_err(input_err)
    }

    /// Overwrites node velocities (n, 2) m/s of deformable bodies.
    fn set_velocities(&mut self, py: Python<'_>, velocities: &Bound<'_, PyAny>) -> PyResult<()> {
        let v = real_rows(py, velocities, "velocities", 2)?;
        self.inner.set_velocities(&v).map_err(input_err)
    }

    /// Advances `n` steps with the GIL released; calls `progress(step, time, dt)` every
    /// `every` steps; Ctrl-C (KeyboardInterrupt) stops within about 0.05 s of wall time,
    /// between two steps (state consistent, the run can go on).
    #[pyo3(signature = (n, progress=None, every=1000))]
    fn step(mut slf: PyRefMut<'_, Self>, py: Python<'_>, n: i64, progress: Option<&Bound<'_, PyAny>>, every: i64) -> PyResult<()> {
        if n < 0 || every < 1 {
            return Err(PyValueError::new_err(format!("step(n = {n}, every = {every}): n must be >= 0 and every >= 1")));
        }
        let (n, every) = (n as u64, every as u64);
        let target = slf.inner.step_count() + n;
        Self::run_chunks(&mut slf, py, progress, every, |s| target - s.step_count())
    }

    /// Advances until the time reaches `t` (s); same options as `step`.
    #[pyo3(signature = (t, progress=None, every=1000))]
    fn run_until(mut slf: PyRefMut<'_, Self>, py: Python<'_>, t: f64, progress: Option<&Bound<'_, PyAny>>, every: i64) -> PyResult<()> {
        if !t.is_finite() || every < 1 {
            return Err(PyValueError::new_err(format!("run_until(t = {t}, every = {every}): t must be finite and every >= 1")));
        }
        let every = every as u64;
        // Steps left at the current dt (re-estimated as the run goes).
        Self::run_chunks(&mut slf, py, progress, every, |s| if s.time() >= t { 0 } else { ((t - s.time()) / s.dt()).ceil().max(1.0) as u64 })
    }

    /// Node positions (n, 2), m.
    #[getter]
    fn positions<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        rows_to_py(py, self.inner.positions())
    }

    /// Node velocities at the last half step (n, 2), m/s.
    #[getter]
    fn velocities<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        rows_to_py(py, self.inner.velocities())
    }

    /// Reference node coordinates (n, 2), m.
    #[getter]
    fn reference_positions<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        rows_to_py(py, &self.inner.model().x0)
    }

    /// Lumped nodal masses (n,), kg.
    #[getter]
    fn node_masses<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.inner.model().mass)
    }

    /// Body of each node (n,).
    #[getter]
    fn node_body<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u32>> {
        PyArray1::from_slice(py, &self.inner.model().node_body)
    }

    /// Body of each element (e,), triangles first then quads.
    #[getter]
    fn element_body<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u32>> {
        PyArray1::from_slice(py, &self.inner.model().elem_body)
    }

    /// Node indices of body `b` (ascending).
    fn body_nodes<'py>(&self, py: Python<'py>, body: i64) -> PyResult<Bound<'py, PyArray1<u32>>> {
        let m = self.inner.model();
        Ok(PyArray1::from_slice(py, m.body_nodes(index(body, "body", m.bodies.len())?)))
    }

    /// Mass (kg), polar moment of inertia (kg m²) and current centroid (m) of body `b`.
    fn body_properties(&self, body: i64) -> PyResult<(f64, f64, (f64, f64))> {
        let m = self.inner.model();
        let body = index(body, "body", m.bodies.len())?;
        let b = &m.bodies[body];
        let c = self.inner.body_centroid(body);
        Ok((b.mass, b.inertia, (c.x, c.y)))
    }

    /// Mass-weighted velocity (vx, vy) m/s and spin rad/s (counter-clockwise) of body `b`.
    fn body_motion(&self, body: i64) -> PyResult<((f64, f64), f64)> {
        let body = index(body, "body", self.inner.model().bodies.len())?;
        let (v, w) = self.inner.body_motion(body);
        Ok(((v.x, v.y), w))
    }

    /// Total contact force (fx, fy) N on body `b` at the last step, and its numbers of
    /// contact points with other bodies and with obstacles.
    fn body_contact_force(&self, body: i64) -> PyResult<((f64, f64), usize, usize)> {
        let body = index(body, "body", self.inner.model().bodies.len())?;
        let (f, nb, no) = self.inner.body_contact_force(body);
        Ok(((f.x, f.y), nb, no))
    }

    /// Number of nodes.
    #[getter]
    fn n_nodes(&self) -> usize {
        self.inner.positions().len()
    }

    /// Number of elements.
    #[getter]
    fn n_elements(&self) -> usize {
        self.inner.model().n_elements()
    }

    /// Number of bodies.
    #[getter]
    fn n_bodies(&self) -> usize {
        self.inner.model().bodies.len()
    }

    /// Simulated time, s.
    #[getter]
    fn time(&self) -> f64 {
        self.inner.time()
    }

    /// Steps taken.
    #[getter]
    fn step_count(&self) -> u64 {
        self.inner.step_count()
    }

    /// Time increment in use, s.
    #[getter]
    fn dt(&self) -> f64 {
        self.inner.dt()
    }

    /// Stable increment and its parts, s: element, element_index, contact, critical,
    /// resolution, and the ratio dt / critical.
    #[getter]
    fn stable_step<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let s = self.inner.stable_step();
        let d = PyDict::new(py);
        d.set_item("element", s.element)?;
        d.set_item("element_index", s.element_index)?;
        d.set_item("contact", s.contact)?;
        d.set_item("critical", s.critical)?;
        d.set_item("resolution", s.resolution)?;
        d.set_item("ratio", self.inner.dt() / s.critical)?;
        Ok(d)
    }

    /// The last energy ledger reading (J) as a dict.
    #[getter]
    fn energies<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        energies_dict(py, &self.inner.energies())
    }

    /// Steps between the energy records now kept (`ledger_interval`, doubled each time
    /// the history reached `history_limit` records since it was last cleared).
    #[getter]
    fn history_stride(&self) -> u64 {
        self.inner.history_stride()
    }

    /// Ledger records so far as a dict of arrays (step, time and every term); `clear` drops them after reading.
    #[pyo3(signature = (clear=false))]
    fn energy_history<'py>(&mut self, py: Python<'py>, clear: bool) -> PyResult<Bound<'py, PyDict>> {
        let h = self.inner.energy_history();
        let d = PyDict::new(py);
        d.set_item("step", PyArray1::from_vec(py, h.iter().map(|r| r.step).collect()))?;
        d.set_item("time", PyArray1::from_vec(py, h.iter().map(|r| r.time).collect()))?;
        for (k, name) in Energies::NAMES.iter().enumerate() {
            d.set_item(*name, PyArray1::from_vec(py, h.iter().map(|r| r.energies.to_array()[k]).collect()))?;
        }
        if clear {
            self.inner.clear_energy_history();
        }
        Ok(d)
    }

    /// Active contact points of the last step as a dict of arrays: element_a (m,),
    /// element_b (m,) (-1 - obstacle index for obstacles), point (m, 2) m, normal (m, 2)
    /// (from B to A), depth (m,) m, normal_force (m,) N, tangential_force (m,) N (along
    /// (-n_y, n_x)), tangential_vector (m, 2) N, the force on A.
    fn contacts<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let c: Vec<_> = self.inner.contacts().collect();
        let d = PyDict::new(py);
        d.set_item("element_a", PyArray1::from_vec(py, c.iter().map(|p| p.a as i64).collect()))?;
        d.set_item(
            "element_b",
            PyArray1::from_vec(py, c.iter().map(|p| if p.b & OBSTACLE_BIT != 0 { -1 - (p.b & !OBSTACLE_BIT) as i64 } else { p.b as i64 }).collect()),
        )?;
        d.set_item("point", rows_to_py(py, &c.iter().map(|p| self.inner.contact_location(p)).collect::<Vec<_>>()))?;
        d.set_item("normal", rows_to_py(py, &c.iter().map(|p| p.normal).collect::<Vec<_>>()))?;
        d.set_item("depth", PyArray1::from_vec(py, c.iter().map(|p| p.depth).collect()))?;
        d.set_item("normal_force", PyArray1::from_vec(py, c.iter().map(|p| p.fn_total).collect()))?;
        d.set_item("tangential_force", PyArray1::from_vec(py, c.iter().map(|p| p.ft.dot(&Vec2::new(-p.normal.y, p.normal.x))).collect()))?;
        d.set_item("tangential_vector", rows_to_py(py, &c.iter().map(|p| p.ft).collect::<Vec<_>>()))?;
        Ok(d)
    }

    /// Cauchy stress (e, 4) Pa and Almansi strain (e, 4), global frame, columns xx, yy, xy, zz.
    fn element_stress_strain<'py>(&self, py: Python<'py>) -> (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<f64>>) {
        let ss = self.inner.element_stress_strain();
        let mut s = Array2::<f64>::zeros((ss.len(), 4));
        let mut e = Array2::<f64>::zeros((ss.len(), 4));
        for (i, (a, b)) in ss.iter().enumerate() {
            for k in 0..4 {
                s[(i, k)] = a[k];
                e[(i, k)] = b[k];
            }
        }
        (PyArray2::from_owned_array(py, s), PyArray2::from_owned_array(py, e))
    }

    /// Force the bodies exert on each obstacle at the last step (o, 2), N.
    #[getter]
    fn reactions<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        rows_to_py(py, self.inner.reactions())
    }

    /// Obstacle names, in index order.
    #[getter]
    fn obstacle_names(&self) -> Vec<String> {
        self.inner.obstacles().iter().map(|o| o.name.clone()).collect()
    }

    /// Obstacle positions at the current time (o, 2), m.
    #[getter]
    fn obstacle_positions<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let t = self.inner.time();
        rows_to_py(py, &self.inner.obstacles().iter().map(|o| o.position(t)).collect::<Vec<_>>())
    }

    /// Nodal internal plus contact forces of the last step (n, 2), N.
    #[getter]
    fn node_forces<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        rows_to_py(py, self.inner.node_forces())
    }

    /// Counters and phase times: pairs, contact_points, builds, max_depth (m),
    /// max_depth_run (m), max_depth_fraction_run, times (dict, s), skin (m).
    #[getter]
    fn stats<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let s = self.inner.stats();
        let d = PyDict::new(py);
        d.set_item("pairs", s.pairs)?;
        d.set_item("contact_points", s.contact_points)?;
        d.set_item("builds", s.builds)?;
        d.set_item("max_depth", s.max_depth)?;
        d.set_item("max_depth_run", s.max_depth_run)?;
        d.set_item("max_depth_fraction_run", s.max_depth_fraction_run)?;
        d.set_item("skin", self.inner.skin())?;
        let t = PyDict::new(py);
        t.set_item("elements", s.times.elements)?;
        t.set_item("broad_phase", s.times.broad_phase)?;
        t.set_item("narrow_phase", s.times.narrow_phase)?;
        t.set_item("scatter", s.times.scatter)?;
        t.set_item("integration", s.times.integration)?;
        t.set_item("ledger", s.times.ledger)?;
        d.set_item("times", t)?;
        Ok(d)
    }

    /// Bytes the engine holds for this simulation, by part (a dict of ints; the
    /// allocations of its arrays: model, node state, elements, contact shapes and
    /// forces, Verlet list, grid, contact history, contact points, the rest).
    #[getter]
    fn memory<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (part, bytes) in self.inner.memory() {
            d.set_item(part, bytes)?;
        }
        Ok(d)
    }

    /// Effects switched on, as a dict of booleans.
    #[getter]
    fn effects<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        effects_dict(py, &self.inner.config().effects)
    }

    /// The full dynamic state (positions, velocities, time, step, contact history…) as bytes.
    fn save_state<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        PyBytes::new(py, &self.inner.save_state())
    }

    /// Restores a state from `save_state`; with `allow_extension` the saved model may be
    /// a prefix of this one (e.g. a settled bed restored into bed + projectile).
    #[pyo3(signature = (state, allow_extension=false))]
    fn load_state(&mut self, state: &[u8], allow_extension: bool) -> PyResult<()> {
        self.inner.load_state(state, allow_extension).map_err(input_err)
    }
}

/// Quad mesh of a disk: (nodes (n, 2) m, quads (q, 4)); level 0 has 32 quads.
#[pyfunction]
#[pyo3(signature = (centre, radius, level=0))]
fn disk_mesh<'py>(py: Python<'py>, centre: (f64, f64), radius: f64, level: u32) -> PyResult<(Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<i64>>)> {
    if !(radius.is_finite() && radius > 0.0) || level > 6 {
        return Err(PyValueError::new_err(format!("disk_mesh: radius = {radius} must be > 0 and level = {level} in [0, 6]")));
    }
    if !(centre.0.is_finite() && centre.1.is_finite()) {
        return Err(PyValueError::new_err(format!("disk_mesh: centre = ({}, {}) must be finite (m)", centre.0, centre.1)));
    }
    let (nodes, quads) = dfem_core::mesh::disk(Vec2::new(centre.0, centre.1), radius, level);
    let mut q = Array2::<i64>::zeros((quads.len(), 4));
    for (i, r) in quads.iter().enumerate() {
        for k in 0..4 {
            q[(i, k)] = r[k] as i64;
        }
    }
    Ok((rows_to_py(py, &nodes), PyArray2::from_owned_array(py, q)))
}

/// Estimated memory (bytes) of a model with these counts, engine and simulation
/// (`dfem_core::resources::estimate_bytes`).
#[pyfunction]
fn estimate_memory(nodes: u64, triangles: u64, quads: u64, bodies: u64) -> u64 {
    let c = |v: u64| usize::try_from(v).unwrap_or(usize::MAX);
    dfem_core::resources::estimate_bytes(dfem_core::resources::ModelCounts { nodes: c(nodes), triangles: c(triangles), quads: c(quads), bodies: c(bodies) })
}

/// Memory the process may still use, bytes: `DFEM_MEMORY_LIMIT` if set, else the
/// kernel's MemAvailable; None when unknown.
#[pyfunction]
fn available_memory() -> Option<u64> {
    dfem_core::resources::available_bytes()
}

/// The reference study's shake table: (times (k,) s, accelerations (k, 2) m/s²).
#[pyfunction]
fn shake_schedule<'py>(py: Python<'py>) -> (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray2<f64>>) {
    let s = paper_shake_schedule();
    let (t, v): (Vec<f64>, Vec<Vec2>) = s.rows().unzip();
    (PyArray1::from_vec(py, t), rows_to_py(py, &v))
}

/// Damping ratio of the non-pulling dashpot that gives restitution `e`.
#[pyfunction]
fn damping_ratio_for_restitution(e: f64) -> PyResult<f64> {
    if !(e > 0.0 && e <= 1.0) {
        return Err(PyValueError::new_err(format!("e = {e}: must be in (0, 1]")));
    }
    Ok(dfem_core::contact::law::damping_ratio_for_restitution(e))
}

/// The Python module.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Simulation>()?;
    m.add("SimulationError", m.py().get_type::<SimulationError>())?;
    m.add("CONFIG_KEYS", CONFIG_KEYS.to_vec())?;
    m.add("ENERGY_NAMES", Energies::NAMES.to_vec())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_function(wrap_pyfunction!(disk_mesh, m)?)?;
    m.add_function(wrap_pyfunction!(shake_schedule, m)?)?;
    m.add_function(wrap_pyfunction!(estimate_memory, m)?)?;
    m.add_function(wrap_pyfunction!(available_memory, m)?)?;
    m.add_function(wrap_pyfunction!(damping_ratio_for_restitution, m)?)?;
    Ok(())
}
