//! `drcbf.System`: a declaration parsed at run time ([`DynamicSystem`]).

use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use drcbf::System as _;
use drcbf::model::DynamicSystem;

use crate::convert::{items, number, vector};
use crate::errors::{OrRaise, guard};

/// A control-affine system ``x' = f(x) + g(x) u + d`` declared as text.
///
/// ``System(text, params=None)`` parses exactly what goes inside ``drcbf::system! { ... }``
/// in Rust (the same grammar and checks): ``params``, ``states``, ``inputs``,
/// ``disturbances { w -> state }``, ``dynamics { dot(x) = ...; }``, ``barriers { b = ...; }``
/// and an optional ``lyapunov = ...;``. Every mistake raises ``DeclarationError`` with its
/// ``line`` and ``column`` (and all of them in ``diagnostics``).
///
/// Parameters are read and set by name: ``sys["v"]``, ``sys["v"] = 1.5``,
/// ``sys.set_parameter("v", 1.5)``, or ``params={"v": 1.5}`` at construction.
///
/// >>> sys = drcbf.System('''
/// ...     struct Cart {
/// ...         params { k: f64 = 2.0 }
/// ...         states { x, v }
/// ...         inputs { u }
/// ...         disturbances { w -> v }
/// ...         dynamics { dot(x) = v; dot(v) = -k * x + u + w; }
/// ...         barriers { wall = 1.0 - x; }
/// ...     }''')
/// >>> sys.states, sys.disturbances, sys["k"]
/// (['x', 'v'], {'w': 'v'}, 2.0)
#[pyclass(module = "drcbf", name = "System", from_py_object)]
#[derive(Clone)]
pub struct PySystem {
    pub inner: DynamicSystem,
}

impl PySystem {
    fn apply(&mut self, params: Option<&Bound<'_, PyAny>>) -> PyResult<()> {
        if let Some(params) = params {
            for (name, value) in items(params, "params")? {
                let v = number(&value, &format!("params[{name}]"))?;
                self.inner.set_parameter(&name, v).or_raise()?;
            }
        }
        Ok(())
    }
}

/// `name = value` pairs, comma separated.
pub fn parameter_text(sys: &DynamicSystem) -> String {
    sys.model()
        .parameters
        .iter()
        .zip(sys.parameter_list())
        .map(|(n, v)| format!("{n}={v}"))
        .collect::<Vec<_>>()
        .join(", ")
}

#[pymethods]
impl PySystem {
    #[new]
    #[pyo3(signature = (text, params = None))]
    fn new(text: &str, params: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        let mut sys = guard(|| {
            Ok(PySystem {
                inner: DynamicSystem::parse(text).or_raise()?,
            })
        })?;
        sys.apply(params)?;
        Ok(sys)
    }

    /// The system declared in the file at ``path`` (same rules as ``System(text)``;
    /// ``DeclarationError`` if the file cannot be read).
    #[staticmethod]
    #[pyo3(signature = (path, params = None))]
    fn from_file(path: std::path::PathBuf, params: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        let mut sys = guard(|| {
            Ok(PySystem {
                inner: DynamicSystem::from_file(&path).or_raise()?,
            })
        })?;
        sys.apply(params)?;
        Ok(sys)
    }

    /// The declared name of the system (``struct Name``).
    #[getter]
    fn name(&self) -> &'static str {
        self.inner.model().name
    }

    /// State names, in declaration order (the order of ``x``).
    #[getter]
    fn states(&self) -> Vec<&'static str> {
        self.inner.model().states.to_vec()
    }

    /// Input names, in declaration order (the order of ``u``).
    #[getter]
    fn inputs(&self) -> Vec<&'static str> {
        self.inner.model().inputs.to_vec()
    }

    /// Disturbance channels: ``{channel: state it enters}``, in declaration order.
    #[getter]
    fn disturbances<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let model = self.inner.model();
        let d = PyDict::new(py);
        for c in model.disturbances {
            d.set_item(c.name, model.states[c.state])?;
        }
        Ok(d)
    }

    /// Barrier names, in declaration order.
    #[getter]
    fn barriers(&self) -> Vec<&'static str> {
        self.inner.model().barriers.iter().map(|b| b.name).collect()
    }

    /// The parameters and their current values: ``{name: value}`` (a copy).
    #[getter]
    fn parameters<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (n, v) in self
            .inner
            .model()
            .parameters
            .iter()
            .zip(self.inner.parameter_list())
        {
            d.set_item(n, v)?;
        }
        Ok(d)
    }

    /// The declared defaults of the parameters: ``{name: value}``.
    #[getter]
    fn defaults<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (n, v) in self
            .inner
            .model()
            .parameters
            .iter()
            .zip(self.inner.defaults())
        {
            d.set_item(n, v)?;
        }
        Ok(d)
    }

    /// Whether the declaration has ``lyapunov = ...`` (needed by ``IssClf``).
    #[getter]
    fn has_lyapunov(&self) -> bool {
        self.inner.model().lyapunov_reads.is_some()
    }

    /// The value of parameter ``name`` (``ParameterError`` if it is not declared).
    fn __getitem__(&self, name: &str) -> PyResult<f64> {
        match self.inner.parameter(name) {
            Some(v) => Ok(v),
            // The library's own message: the unknown-parameter error of `set_parameter`.
            None => {
                let mut probe = self.inner.clone();
                probe.set_parameter(name, 0.0).or_raise()?;
                Ok(f64::NAN)
            }
        }
    }

    fn __setitem__(&mut self, name: &str, value: &Bound<'_, PyAny>) -> PyResult<()> {
        self.set_parameter(name, value)
    }

    fn __contains__(&self, name: &str) -> bool {
        self.inner.parameter(name).is_some()
    }

    /// Sets parameter ``name`` to ``value`` (finite). ``ParameterError`` names an unknown
    /// parameter (and lists the declared ones) or a non-finite value; the system is
    /// unchanged then.
    fn set_parameter(&mut self, name: &str, value: &Bound<'_, PyAny>) -> PyResult<()> {
        let v = number(value, name)?;
        self.inner.set_parameter(name, v).or_raise()
    }

    /// A copy with its own parameter values.
    fn copy(&self) -> Self {
        self.clone()
    }

    /// ``f(x)``: the drift at state ``x`` (without the disturbance).
    fn drift<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let model = self.inner.model();
        let x = vector(x, "x", Some(model.state_dim()))?;
        let mut f = vec![0.0; model.state_dim()];
        guard(|| {
            self.inner.drift(&x, &mut f);
            Ok(())
        })?;
        Ok(PyArray1::from_vec(py, f))
    }

    /// ``f(x) + g(x) u``: the nominal rate at state ``x`` and input ``u``.
    fn rate<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        u: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let model = self.inner.model();
        let x = vector(x, "x", Some(model.state_dim()))?;
        let u = vector(u, "u", Some(model.input_dim()))?;
        let mut rate = vec![0.0; model.state_dim()];
        let mut scratch = vec![0.0; model.input_entries.len()];
        guard(|| {
            self.inner.nominal_rate(&x, &u, &mut rate, &mut scratch);
            Ok(())
        })?;
        Ok(PyArray1::from_vec(py, rate))
    }

    /// The barrier values ``{name: b(x)}`` at state ``x``.
    fn barrier_values<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let model = self.inner.model();
        let x = vector(x, "x", Some(model.state_dim()))?;
        let d = PyDict::new(py);
        for (k, b) in model.barriers.iter().enumerate() {
            let v = guard(|| Ok(self.inner.barrier(k, &x)))?;
            d.set_item(b.name, v)?;
        }
        Ok(d)
    }

    /// ``V(x)``, or ``None`` if the declaration has no Lyapunov function.
    fn lyapunov(&self, x: &Bound<'_, PyAny>) -> PyResult<Option<f64>> {
        let x = vector(x, "x", Some(self.inner.model().state_dim()))?;
        guard(|| Ok(self.inner.lyapunov(&x)))
    }

    fn __repr__(&self) -> String {
        let model = self.inner.model();
        let channels: Vec<String> = model
            .disturbances
            .iter()
            .map(|d| format!("{} -> {}", d.name, model.states[d.state]))
            .collect();
        format!(
            "System({}: states [{}], inputs [{}], disturbances {{{}}}, barriers [{}], parameters {{{}}}{})",
            model.name,
            model.states.join(", "),
            model.inputs.join(", "),
            channels.join(", "),
            model
                .barriers
                .iter()
                .map(|b| b.name)
                .collect::<Vec<_>>()
                .join(", "),
            parameter_text(&self.inner),
            if model.lyapunov_reads.is_some() {
                ", lyapunov"
            } else {
                ""
            },
        )
    }
}
