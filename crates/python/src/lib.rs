//! The Python module `sibap` (pyo3, abi3): decode, validate and encode SIB files, read
//! motion files. The Python-facing documentation is in `sibap.pyi` (the type stubs)
//! and `docs/bindings-python.md`; each function's docstring here is what `help()`
//! shows.

use std::ffi::CString;
use std::path::PathBuf;

use pyo3::exceptions::{PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyByteArray, PyBytes, PyDict, PyTuple};

use sibap::{DecodeIntoError, DecoderOptions, SibError};
use sibap_encoder::predictive::{encode_predictive, PredictiveOptions};
use sibap_encoder::{EncodeError, EncodeOptions, Goal, SearchMode, Settings};
use sibap_motion::{FrameRate, Motion};

/// The exception class, defined in Python so that it has a natural constructor and
/// message: `SibError(code, offset, message)`.
const ERRORS_PY: &str = r#"
class SibError(ValueError):
    """A SIB file was rejected.

    Attributes: ``code`` (the spec's error-code name, e.g. ``"BAD_CRC"``), ``offset``
    (absolute byte offset of the field at fault), ``message`` (the explanation).
    ``str(e)`` is ``"CODE at byte N: message"``, the reference decoder's format.
    """

    def __init__(self, code, offset, message):
        super().__init__(code, offset, message)
        self.code = code
        self.offset = offset
        self.message = message

    def __str__(self):
        return f"{self.code} at byte {self.offset}: {self.message}"

    def __reduce__(self):
        return (type(self), (self.code, self.offset, self.message))


SibError.__module__ = "sibap"
"#;

fn sib_error(py: Python<'_>, e: &SibError) -> PyErr {
    let class = match py.import("sibap").and_then(|m| m.getattr("SibError")) {
        Ok(c) => c,
        Err(err) => return err,
    };
    match class.call1((e.code.name(), e.offset, e.message.as_str())) {
        Ok(obj) => PyErr::from_value(obj),
        Err(err) => err,
    }
}

/// The bytes of a SIB file: `bytes`, `bytearray`, `memoryview` (copied), or a path
/// (`str` / `os.PathLike`) that is read.
enum Input<'py> {
    Borrowed(Bound<'py, PyBytes>),
    Owned(Vec<u8>),
}

impl Input<'_> {
    fn bytes(&self) -> &[u8] {
        match self {
            Input::Borrowed(b) => b.as_bytes(),
            Input::Owned(v) => v,
        }
    }
}

fn input<'py>(data: &Bound<'py, PyAny>) -> PyResult<Input<'py>> {
    if let Ok(b) = data.cast::<PyBytes>() {
        return Ok(Input::Borrowed(b.clone()));
    }
    if let Ok(b) = data.cast::<PyByteArray>() {
        return Ok(Input::Owned(b.to_vec()));
    }
    if let Ok(path) = data.extract::<PathBuf>() {
        return std::fs::read(&path).map(Input::Owned).map_err(|e| pyo3::exceptions::PyOSError::new_err(format!("{}: {e}", path.display())));
    }
    // memoryview and other buffer objects (only those: `bytes(12345)` would make
    // zeros): through memoryview(), then bytes().
    let builtins = data.py().import("builtins")?;
    match builtins.getattr("memoryview")?.call1((data,)) {
        Ok(view) => Ok(Input::Borrowed(view.call_method0("tobytes")?.cast_into::<PyBytes>()?)),
        Err(_) => Err(PyTypeError::new_err(format!(
            "expected bytes, bytearray, a buffer, str or os.PathLike, not {}",
            data.get_type().name().map(|n| n.to_string()).unwrap_or_else(|_| "?".into())
        ))),
    }
}

/// A float32 `numpy.ndarray` of shape (n, m) over a new bytearray that `fill` writes.
fn f32_array<'py>(py: Python<'py>, n: usize, m: usize, fill: impl FnOnce(&mut [f32]) -> PyResult<()>) -> PyResult<Bound<'py, PyAny>> {
    let len = n.checked_mul(m).and_then(|v| v.checked_mul(4)).ok_or_else(|| PyValueError::new_err("array too large"))?;
    let buf = PyByteArray::new_with(py, len, |bytes| {
        // SAFETY: any bit pattern is a valid f32; align_to_mut only reinterprets.
        let (pre, floats, _) = unsafe { bytes.align_to_mut::<f32>() };
        if pre.is_empty() {
            fill(floats)
        } else {
            // An unaligned buffer (never seen from CPython's allocator): go through a copy.
            let mut tmp = vec![0f32; n * m];
            fill(&mut tmp)?;
            for (d, v) in bytes.chunks_exact_mut(4).zip(&tmp) {
                d.copy_from_slice(&v.to_ne_bytes());
            }
            Ok(())
        }
    })?;
    let np = py.import("numpy")?;
    let arr = np.getattr("frombuffer")?.call1((buf, np.getattr("float32")?))?;
    arr.call_method1("reshape", ((n, m),))
}

/// decode(data) -> numpy.ndarray
///
/// Decode a whole SIB file, SIB 1.x or compact (SIB 1.5: a file beginning with
/// ``8A 53 49 63`` is decoded as compact, spec 14.1). ``data``: the file's bytes
/// (``bytes``, ``bytearray``, a buffer) or its path (``str`` / ``os.PathLike``).
/// Returns a float32 array of shape
/// ``(frame_count, source_dofs)``: frame after frame, source DOF order, bit-exact
/// (spec 7.1). Raises ``SibError`` (code, offset, message) for an invalid file and
/// ``OSError`` when a path cannot be read. The default limits of spec 8 apply.
#[pyfunction]
fn decode<'py>(py: Python<'py>, data: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
    let input = input(data)?;
    let bytes = input.bytes();
    let opts = DecoderOptions::default();
    if sibap::compact::is_compact(bytes) {
        // Expanded chunk by chunk into the reference decoder (its CRC, at its end, first).
        let d = py.detach(|| sibap::compact::decode(bytes, opts)).map_err(|e| sib_error(py, &e))?;
        let (n, m) = (d.header.frame_count as usize, d.header.source_dofs as usize);
        return f32_array(py, n, m, |out| {
            out.copy_from_slice(&d.frames);
            Ok(())
        });
    }
    let header = sibap::read_header(bytes, &opts.limits).map_err(|e| sib_error(py, &e))?;
    let (n, m) = (header.frame_count as usize, header.source_dofs as usize);
    f32_array(py, n, m, |out| {
        let r = py.detach(|| sibap::decode_into(bytes, out, opts));
        match r {
            Ok(_) => Ok(()),
            Err(DecodeIntoError::File(e)) => Err(sib_error(py, &e)),
            #[allow(unreachable_patterns)]
            Err(e) => Err(PyRuntimeError::new_err(e.to_string())),
        }
    })
}

/// read_header(data) -> dict
///
/// Read and validate only the file's header (``HEAD``). Returns a dict with
/// ``version``, ``profile``, ``pose_masked``, ``columns_sorted``, ``index_bits``, ``frame_rate`` (num, den), ``fps``,
/// ``frame_count``, ``source_dofs``, ``coded_dofs``, ``fdf``, ``segment_frames``,
/// ``column_order`` and ``initial_pose``. Raises ``SibError``. A compact file (SIB
/// 1.5) must be whole (its one CRC, checked first, is at its end): the header of the
/// SIB 1.x file it stands for (version 1.4).
#[pyfunction]
fn read_header<'py>(py: Python<'py>, data: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyDict>> {
    let input = input(data)?;
    let bytes = input.bytes();
    let limits = DecoderOptions::default().limits;
    let h = sibap::read_header_any(bytes, &limits);
    let h = h.map_err(|e| sib_error(py, &e))?;
    let d = PyDict::new(py);
    d.set_item("version", format!("{}.{}", sibap::format::VERSION_MAJOR, h.version_minor))?;
    d.set_item("profile", h.profile as u8)?;
    // SIB 1.2: the initial pose was stored masked (R-HEAD-15); `initial_pose` is whole either way.
    d.set_item("pose_masked", h.pose_masked)?;
    // SIB 1.3: the column order was not stored (R-HEAD-16); `column_order` is whole either way.
    d.set_item("columns_sorted", h.columns_sorted)?;
    d.set_item("index_bits", h.index_bits)?;
    d.set_item("frame_rate", (h.frame_rate.num, h.frame_rate.den))?;
    d.set_item("fps", h.frame_rate.num as f64 / h.frame_rate.den as f64)?;
    d.set_item("frame_count", h.frame_count)?;
    d.set_item("source_dofs", h.source_dofs)?;
    d.set_item("coded_dofs", h.coded_dofs())?;
    d.set_item("fdf", h.fdf)?;
    d.set_item("segment_frames", h.segment_frames)?;
    d.set_item("column_order", h.column_order.clone())?;
    d.set_item("initial_pose", h.initial_pose.clone())?;
    Ok(d)
}

fn json_loads<'py>(py: Python<'py>, text: &str) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?.getattr("loads")?.call1((text,))
}

/// validate(data) -> dict
///
/// Check a SIB file against every rule of the spec (a compact file: its expansion, the
/// offsets mapped back to the compact bytes, with ``container`` ``"compact"`` and
/// ``expansion_bytes``, as ``sibap validate`` does). Never raises for an invalid file:
/// returns the report as a dict: ``valid`` (bool), ``errors``, ``warnings``,
/// ``infos`` (counts), ``file_size``, ``spec``, ``validator``, ``summary`` (what the
/// file holds, or None) and ``issues``: a list of dicts with ``severity``
/// (``"error"``, ``"warning"``, ``"info"``), ``code`` (a spec error-code name or a
/// ``W_``/``I_`` code), ``offset`` (byte) and ``message``.
#[pyfunction]
fn validate<'py>(py: Python<'py>, data: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
    let input = input(data)?;
    let bytes = input.bytes();
    let report = py.detach(|| sibap::validator::validate(bytes));
    let json = serde_json::to_string(&report).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    json_loads(py, &json)
}

fn frame_rate(obj: &Bound<'_, PyAny>) -> PyResult<FrameRate> {
    if let Ok((num, den)) = obj.extract::<(u32, u32)>() {
        if num == 0 || den == 0 {
            return Err(PyValueError::new_err("frame rate (num, den) must both be at least 1"));
        }
        return Ok(FrameRate::new(num, den));
    }
    let text = obj.str()?.to_string();
    text.parse::<FrameRate>().map_err(PyValueError::new_err)
}

fn motion_dict<'py>(py: Python<'py>, m: &Motion) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let (n, dofs) = (m.frame_count(), m.dof_count());
    d.set_item("name", &m.name)?;
    d.set_item("frame_rate", (m.frame_rate.num, m.frame_rate.den))?;
    d.set_item("fps", m.frame_rate.fps())?;
    d.set_item(
        "frames",
        f32_array(py, n, dofs, |out| {
            out.copy_from_slice(&m.values[..n * dofs]);
            Ok(())
        })?,
    )?;
    d.set_item("dof_names", m.dof_names.clone())?;
    d.set_item("bap_ids", m.bap_ids.clone())?;
    let skeleton = match &m.skeleton {
        Some(s) => json_loads(py, &serde_json::to_string(s).map_err(|e| PyRuntimeError::new_err(e.to_string()))?)?,
        None => py.None().into_bound(py),
    };
    d.set_item("skeleton", skeleton)?;
    Ok(d)
}

/// read_motion(path, asf=None, fps=None) -> dict
///
/// Read a motion file by its extension: ``.amc`` (Acclaim, with its skeleton: ``asf``,
/// else the ``.asf`` beside it), ``.bvh`` or ``.bap`` (MPEG-4 BAP text). ``fps``
/// replaces the file's frame rate (AMC files carry none: 120 by default); an int, a
/// float, a string such as ``"30000/1001"`` or a ``(num, den)`` tuple.
///
/// Returns a dict: ``name``, ``frame_rate`` (num, den), ``fps`` (float), ``frames``
/// (float32 array of shape (n, dofs)), ``dof_names`` (one per column, e.g.
/// ``"lfemur.rx"``), ``bap_ids`` (MPEG-4 BAP ids of the columns, or None) and
/// ``skeleton`` (a dict: ``convention``, ``joints`` with ``name``, ``parent``,
/// ``offset``, ``axis``, ``axis_order``, ``channels``, ``end_site``; ``cm_per_unit``,
/// ``degrees``; or None). Raises ``ValueError`` for a file that cannot be parsed.
#[pyfunction]
#[pyo3(signature = (path, asf=None, fps=None))]
fn read_motion<'py>(py: Python<'py>, path: PathBuf, asf: Option<PathBuf>, fps: Option<&Bound<'py, PyAny>>) -> PyResult<Bound<'py, PyDict>> {
    let rate = fps.map(frame_rate).transpose()?;
    let m = py.detach(|| sibap_motion::load(&path, asf.as_deref(), rate)).map_err(|e| PyValueError::new_err(e.to_string()))?;
    motion_dict(py, &m)
}

fn encode_error(e: EncodeError) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// encode(array, fps, skeleton=None, max_def_cm=None, mode="predictive", *, max_error_cm=None, max_ratio=None, dof_names=None, bap_ids=None, segment_frames=None, fdf=None, k=None, anchor_every=None) -> bytes
///
/// Encode a motion (``array``: shape (frames, dofs), any real dtype; converted to
/// float32) at frame rate ``fps`` into SIB bytes with the reference encoder.
///
/// - ``skeleton``: the dict ``read_motion`` gives (its channels name the columns), or
///   None. With a skeleton, errors are joint positions in cm (file units without a
///   known scale); without, value units.
/// - ``mode``: ``"predictive"`` (SIB 1.1 predictive segments, the smallest files; the
///   default), ``"prefix"`` (the same residuals and frames as SIB 1.4 prefix-coded
///   segments, mode 3: a few per cent larger, cheaper to decode), ``"improved"`` (SIB 1.0 BAP-Indexing/Sparsing with the improved
///   encoder's choices) or ``"paper"`` (SIB 1.0 with the paper's choices).
/// - goal: ``max_def_cm`` (DEF at most X; the predictive default is 2), or
///   ``max_error_cm`` (largest joint error at most X), or, for the 1.0 modes,
///   ``max_ratio`` (minimise size x DEF within ``max_ratio * 4mn`` bytes; the default
///   of those modes, with 1).
/// - ``dof_names``: one per column (default ``dof0``, ``dof1``, ...); ``bap_ids``:
///   MPEG-4 BAP ids of the columns, for the BAP profile.
/// - ``segment_frames`` (``n_d``), ``fdf`` (1.0 modes: float columns ``F``; with both
///   given and no goal the parameters are fixed), ``k`` (1.0 modes: the sparsing
///   coefficient ``K``, default 0.1; 0 disables sparsing), ``anchor_every`` (an anchor on every
///   N-th segment).
///
/// Raises ``ValueError`` for a motion or options that cannot be encoded.
#[pyfunction]
#[pyo3(signature = (array, fps, skeleton=None, max_def_cm=None, mode="predictive", *, max_error_cm=None, max_ratio=None, dof_names=None, bap_ids=None, segment_frames=None, fdf=None, k=None, anchor_every=None))]
#[allow(clippy::too_many_arguments)]
fn encode<'py>(
    py: Python<'py>,
    array: &Bound<'py, PyAny>,
    fps: &Bound<'py, PyAny>,
    skeleton: Option<&Bound<'py, PyAny>>,
    max_def_cm: Option<f64>,
    mode: &str,
    max_error_cm: Option<f64>,
    max_ratio: Option<f64>,
    dof_names: Option<Vec<String>>,
    bap_ids: Option<Vec<u16>>,
    segment_frames: Option<u16>,
    fdf: Option<u16>,
    k: Option<f64>,
    anchor_every: Option<u32>,
) -> PyResult<Bound<'py, PyBytes>> {
    let np = py.import("numpy")?;
    let arr = np.getattr("ascontiguousarray")?.call1((array, np.getattr("float32")?))?;
    let shape: Vec<usize> = arr.getattr("shape")?.extract()?;
    let [_, m] = shape[..] else {
        return Err(PyValueError::new_err(format!("array must have 2 dimensions (frames, dofs), not {}", shape.len())));
    };
    let raw = arr.call_method0("tobytes")?;
    let raw = raw.cast::<PyBytes>()?.as_bytes();
    let values: Vec<f32> = raw.chunks_exact(4).map(|c| f32::from_ne_bytes([c[0], c[1], c[2], c[3]])).collect();
    let dof_names = dof_names.unwrap_or_else(|| (0..m).map(|i| format!("dof{i}")).collect());
    if dof_names.len() != m {
        return Err(PyValueError::new_err(format!("{} dof_names for {m} columns", dof_names.len())));
    }
    if let Some(ids) = &bap_ids {
        if ids.len() != m {
            return Err(PyValueError::new_err(format!("{} bap_ids for {m} columns", ids.len())));
        }
    }
    let skeleton = match skeleton {
        Some(s) if !s.is_none() => {
            let text: String = py.import("json")?.getattr("dumps")?.call1((s,))?.extract()?;
            Some(serde_json::from_str::<sibap_motion::Skeleton>(&text).map_err(|e| PyValueError::new_err(format!("skeleton: {e}")))?)
        }
        _ => None,
    };
    let motion = Motion { name: "python".into(), frame_rate: frame_rate(fps)?, dof_names, bap_ids, skeleton, values };
    let bound_goal = match (max_def_cm, max_error_cm) {
        (Some(_), Some(_)) => return Err(PyValueError::new_err("give max_def_cm or max_error_cm, not both")),
        (Some(x), None) => Some(Goal::MaxDefCm(x)),
        (None, Some(x)) => Some(Goal::MaxErrorCm(x)),
        (None, None) => None,
    };
    let bytes = match mode {
        "predictive" | "prefix" => {
            if max_ratio.is_some() || fdf.is_some() || k.is_some() {
                return Err(PyValueError::new_err(format!("max_ratio, fdf and k are options of the 1.0 modes (\"improved\", \"paper\"), not of {mode:?}")));
            }
            let coder = if mode == "prefix" { sibap::predictive::ResidualCoder::Prefix } else { sibap::predictive::ResidualCoder::Rans };
            let opts = PredictiveOptions {
                goal: bound_goal,
                segment_frames: segment_frames.unwrap_or(sibap_encoder::predictive::DEFAULT_SEGMENT_FRAMES),
                anchor_every,
                coder,
                ..PredictiveOptions::default()
            };
            py.detach(|| encode_predictive(&motion, &opts)).map_err(encode_error)?.bytes
        }
        "improved" | "paper" => {
            let mut settings = if mode == "paper" { Settings::paper() } else { Settings::improved() };
            settings.anchor_every = anchor_every;
            let default_goal = bound_goal.is_none() && max_ratio.is_none() && !(fdf.is_some() && segment_frames.is_some());
            let goal = match (bound_goal, max_ratio) {
                (Some(_), Some(_)) => return Err(PyValueError::new_err("give one goal: max_def_cm, max_error_cm or max_ratio")),
                (Some(g), None) => Some(g),
                (None, Some(f)) => Some(Goal::MinMerit { max_ratio: f }),
                (None, None) if fdf.is_some() && segment_frames.is_some() => None,
                (None, None) => Some(Goal::MinMerit { max_ratio: sibap_encoder::DEFAULT_MAX_RATIO }),
            };
            let opts = EncodeOptions { settings, goal, fdf, segment_frames, k, search: SearchMode::Pruned };
            let run = |o: &EncodeOptions| py.detach(|| sibap_encoder::encode(&motion, o));
            match run(&opts) {
                // As the CLI does: the default size budget cannot be met (very short
                // clips): search without one.
                Err(EncodeError::Infeasible(_)) if default_goal => {
                    let mut o = opts.clone();
                    o.goal = Some(Goal::MinMerit { max_ratio: f64::INFINITY });
                    run(&o).map_err(encode_error)?.bytes
                }
                r => r.map_err(encode_error)?.bytes,
            }
        }
        other => return Err(PyValueError::new_err(format!("unknown mode {other:?}: expected \"predictive\", \"prefix\", \"improved\" or \"paper\""))),
    };
    Ok(PyBytes::new(py, &bytes))
}

/// SIB (skeletal-animation container) files from Python: ``decode``, ``read_header``,
/// ``validate``, ``encode``, ``read_motion`` and the ``SibError`` exception. See
/// docs/bindings-python.md.
#[pymodule]
#[pyo3(name = "sibap")]
fn sibap_module(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    let code = CString::new(ERRORS_PY).expect("no NUL");
    let errors = PyModule::from_code(py, &code, c"sibap/_errors.py", c"sibap._errors")?;
    m.add("SibError", errors.getattr("SibError")?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("SPEC_VERSION", sibap::conformance::SPEC_VERSION)?;
    m.add("MODES", PyTuple::new(py, ["predictive", "prefix", "improved", "paper"])?)?;
    m.add_function(wrap_pyfunction!(decode, m)?)?;
    m.add_function(wrap_pyfunction!(read_header, m)?)?;
    m.add_function(wrap_pyfunction!(validate, m)?)?;
    m.add_function(wrap_pyfunction!(encode, m)?)?;
    m.add_function(wrap_pyfunction!(read_motion, m)?)?;
    Ok(())
}
