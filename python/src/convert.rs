//! Conversions of Python arguments: vectors of numbers (lists, tuples, NumPy arrays),
//! name-keyed mappings, and option strings.

use numpy::{PyArray1, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyString};

use crate::errors::{Class, err, shape};

static ASARRAY: PyOnceLock<Py<PyAny>> = PyOnceLock::new();

/// `numpy.asarray(obj, dtype=float64)`, flattened check: a vector of `len` numbers
/// (`None`: any length). A scalar is accepted where one number is expected.
pub fn vector(obj: &Bound<'_, PyAny>, what: &str, len: Option<usize>) -> PyResult<Vec<f64>> {
    let py = obj.py();
    if obj.is_instance_of::<PyString>() {
        return Err(shape(
            what,
            &expected(len),
            "str",
            format!("`{what}` must be a sequence of numbers, not a string"),
        ));
    }
    let asarray = ASARRAY.get_or_try_init(py, || -> PyResult<Py<PyAny>> {
        Ok(py.import("numpy")?.getattr("asarray")?.unbind())
    })?;
    let kwargs = PyDict::new(py);
    kwargs.set_item("dtype", "float64")?;
    let array = asarray.bind(py).call((obj,), Some(&kwargs)).map_err(|e| {
        shape(
            what,
            &expected(len),
            "not numbers",
            format!("`{what}` must be numbers: {}", e.value(py)),
        )
    })?;
    let array = array.cast_into::<numpy::PyUntypedArray>()?;
    let dims = array.shape().to_vec();
    let values: Vec<f64> = match dims.len() {
        0 if len.is_none_or(|n| n == 1) => {
            let a = array.cast_into::<numpy::PyArray0<f64>>()?;
            vec![a.readonly().as_array().into_scalar().to_owned()]
        }
        1 => {
            let a = array.cast_into::<PyArray1<f64>>()?;
            a.readonly().as_array().to_vec()
        }
        _ => {
            return Err(shape(
                what,
                &expected(len),
                &format!("{dims:?}"),
                format!(
                    "`{what}` must be a vector{}, got an array of shape {dims:?}",
                    len.map_or(String::new(), |n| format!(" of {n} numbers"))
                ),
            ));
        }
    };
    if let Some(n) = len {
        if values.len() != n {
            return Err(shape(
                what,
                &n.to_string(),
                &values.len().to_string(),
                format!("`{what}` has {} entries, {n} expected", values.len()),
            ));
        }
    }
    Ok(values)
}

fn expected(len: Option<usize>) -> String {
    len.map_or("a vector".into(), |n| n.to_string())
}

/// A finite number.
pub fn number(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<f64> {
    let v: f64 = obj.extract().map_err(|_| {
        shape(
            what,
            "a number",
            &type_name(obj),
            format!("`{what}` must be a number, got {}", type_name(obj)),
        )
    })?;
    Ok(v)
}

/// The Python type name of `obj`.
pub fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "?".into())
}

/// The `(key, value)` pairs of a mapping with string keys (`what` names it in errors).
pub fn items<'py>(
    obj: &Bound<'py, PyAny>,
    what: &str,
) -> PyResult<Vec<(String, Bound<'py, PyAny>)>> {
    let dict = obj.cast::<PyDict>().map_err(|_| {
        err(
            Class::Build,
            "NotAMapping",
            format!("`{what}` must be a dict, got {}", type_name(obj)),
        )
    })?;
    let mut out = Vec::with_capacity(dict.len());
    for (k, v) in dict.iter() {
        let key: String = k.extract().map_err(|_| {
            err(
                Class::Build,
                "KeyNotAString",
                format!("`{what}`: keys must be names (str), got {}", type_name(&k)),
            )
        })?;
        out.push((key, v));
    }
    Ok(out)
}

/// A string option among `choices` (each with its accepted spellings).
pub fn choice<T: Copy>(obj: &str, what: &str, choices: &[(&[&str], T)]) -> PyResult<T> {
    for (names, value) in choices {
        if names.contains(&obj) {
            return Ok(*value);
        }
    }
    let all: Vec<String> = choices
        .iter()
        .map(|(n, _)| format!("\"{}\"", n[0]))
        .collect();
    Err(err(
        Class::Build,
        "UnknownOption",
        format!("`{what}` = \"{obj}\" is not one of {}", all.join(", ")),
    ))
}
