//! The collector-hil plant as an FMI 3.0 co-simulation FMU: the C API around
//! [`collector_hil::fmu::FmuPlant`]. The model description comes from the same variable
//! table (`collector-hil fmu` writes it); the config comes from the FMU's `resources/`.
//!
//! No panic crosses the C ABI: every entry point runs under `catch_unwind` and a panic
//! becomes `fmi3Error` (an instance that panicked refuses further calls but can be freed).

use std::ffi::{CStr, CString, c_char, c_int, c_void};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::PathBuf;

use collector_hil::fmu::{FmuPlant, Kind, Resources, StepEnd, Value};

mod stubs;

/// `fmi3Instance`.
pub type Inst = *mut c_void;
/// `fmi3LogMessageCallback`.
pub type LogCallback = Option<unsafe extern "C" fn(Inst, c_int, *const c_char, *const c_char)>;

/// `fmi3OK`.
pub const OK: c_int = 0;
/// `fmi3Warning`.
pub const WARNING: c_int = 1;
/// `fmi3Discard`.
pub const DISCARD: c_int = 2;
/// `fmi3Error`.
pub const ERROR: c_int = 3;

/// Where an instance is in the FMI 3.0 co-simulation state machine.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum State {
    Instantiated,
    Initialization,
    Step,
    Terminated,
    /// A call panicked: the state is not trusted any more.
    Broken,
}

/// What `fmi3Instance` points to.
struct Instance {
    name: CString,
    env: Inst,
    log: LogCallback,
    state: State,
    core: FmuPlant,
}

impl Instance {
    fn log(&self, status: c_int, message: &str) {
        log_to(self.log, self.env, &self.name, status, message);
    }
}

fn log_to(log: LogCallback, env: Inst, name: &CStr, status: c_int, message: &str) {
    let Some(f) = log else { return };
    let category = if status >= ERROR {
        c"logStatusError"
    } else {
        c"logStatusWarning"
    };
    let text = format!("{}: {message}", name.to_string_lossy()).replace('\0', " ");
    let text = CString::new(text).unwrap_or_default();
    // SAFETY: the importer's callback, with NUL-terminated strings that outlive the call.
    unsafe { f(env, status, category.as_ptr(), text.as_ptr()) };
}

/// Run `body` on the instance behind `instance`, in `allowed` states, catching panics.
///
/// # Safety
/// `instance` is null or a pointer `fmi3InstantiateCoSimulation` returned and not freed.
unsafe fn with(
    instance: Inst,
    call: &str,
    allowed: &[State],
    body: impl FnOnce(&mut Instance) -> c_int,
) -> c_int {
    if instance.is_null() {
        return ERROR;
    }
    // SAFETY: as the caller promises; the importer calls one instance from one thread.
    let inst = unsafe { &mut *(instance as *mut Instance) };
    if !allowed.contains(&inst.state) {
        inst.log(
            ERROR,
            &format!("{call} is not allowed in state {:?}", inst.state),
        );
        return ERROR;
    }
    match catch_unwind(AssertUnwindSafe(|| body(&mut *inst))) {
        Ok(s) => s,
        Err(_) => {
            inst.state = State::Broken;
            inst.log(
                ERROR,
                &format!("{call} failed inside (a panic); free the instance"),
            );
            ERROR
        }
    }
}

/// Log that `call` is not supported and return `fmi3Error`.
///
/// # Safety
/// As [`with`].
unsafe fn refuse(instance: Inst, call: &str) -> c_int {
    // SAFETY: as the caller promises.
    unsafe {
        with(instance, call, &ALL, |i| {
            i.log(
                ERROR,
                &format!("{call} is not supported by this co-simulation FMU"),
            );
            ERROR
        })
    }
}

const ALL: [State; 5] = [
    State::Instantiated,
    State::Initialization,
    State::Step,
    State::Terminated,
    State::Broken,
];
const LIVE: [State; 4] = [
    State::Instantiated,
    State::Initialization,
    State::Step,
    State::Terminated,
];

/// `fmi3GetVersion`.
#[unsafe(no_mangle)]
pub extern "C" fn fmi3GetVersion() -> *const c_char {
    c"3.0".as_ptr()
}

/// `fmi3SetDebugLogging`: errors and warnings are always logged; nothing more to turn on.
///
/// # Safety
/// `instance` is null or from `fmi3InstantiateCoSimulation`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3SetDebugLogging(
    instance: Inst,
    _on: bool,
    _n: usize,
    _categories: *const *const c_char,
) -> c_int {
    // SAFETY: as the caller promises.
    unsafe { with(instance, "fmi3SetDebugLogging", &LIVE, |_| OK) }
}

fn c_str(p: *const c_char) -> Option<String> {
    // SAFETY: a non-null fmi3String is NUL-terminated (the importer's promise).
    (!p.is_null()).then(|| unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned())
}

/// `fmi3InstantiateCoSimulation`: read and validate `resources/`, check the token, build
/// the plant. Null (with the reason logged) when any of it fails.
///
/// # Safety
/// The strings are null or NUL-terminated; `log` is null or a valid callback.
#[unsafe(no_mangle)]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn fmi3InstantiateCoSimulation(
    name: *const c_char,
    token: *const c_char,
    resource_path: *const c_char,
    _visible: bool,
    _logging_on: bool,
    event_mode_used: bool,
    _early_return_allowed: bool,
    _required: *const u32,
    _n_required: usize,
    env: Inst,
    log: LogCallback,
    _intermediate: *const c_void,
) -> Inst {
    let name = CString::new(c_str(name).unwrap_or_default().replace('\0', "")).unwrap_or_default();
    let fail = |m: &str| {
        log_to(log, env, &name, ERROR, m);
        std::ptr::null_mut()
    };
    let built = catch_unwind(AssertUnwindSafe(|| -> Result<FmuPlant, String> {
        if event_mode_used {
            return Err("event mode is not supported (hasEventMode=\"false\")".into());
        }
        let dir = PathBuf::from(
            c_str(resource_path).ok_or("no resource path: the FMU needs its resources/")?,
        );
        let res = Resources::read(&dir).map_err(|e| e.to_string())?;
        let given = c_str(token).unwrap_or_default();
        if given != res.token() {
            return Err(format!(
                "instantiation token {given:?} does not match resources/ in {} ({}): the \
                 resources were edited or belong to another FMU; build it again with \
                 `collector-hil fmu`",
                dir.display(),
                res.token()
            ));
        }
        let cfg = res.load(&dir).map_err(|e| e.to_string())?;
        FmuPlant::new(&cfg).map_err(|e| e.to_string())
    }));
    match built {
        Ok(Ok(core)) => Box::into_raw(Box::new(Instance {
            name: name.clone(),
            env,
            log,
            state: State::Instantiated,
            core,
        })) as Inst,
        Ok(Err(m)) => fail(&m),
        Err(_) => fail("instantiation failed inside (a panic)"),
    }
}

/// `fmi3FreeInstance`.
///
/// # Safety
/// `instance` is null or from `fmi3InstantiateCoSimulation`, and not used afterwards.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3FreeInstance(instance: Inst) {
    if !instance.is_null() {
        // SAFETY: as the caller promises; a panic in a drop is caught, not unwound into C.
        let _ = catch_unwind(|| drop(unsafe { Box::from_raw(instance as *mut Instance) }));
    }
}

/// `fmi3EnterInitializationMode`: the plant starts at t = 0.
///
/// # Safety
/// `instance` is null or from `fmi3InstantiateCoSimulation`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3EnterInitializationMode(
    instance: Inst,
    _tolerance_defined: bool,
    _tolerance: f64,
    start: f64,
    _stop_defined: bool,
    _stop: f64,
) -> c_int {
    // SAFETY: as the caller promises.
    unsafe {
        with(
            instance,
            "fmi3EnterInitializationMode",
            &[State::Instantiated],
            |i| {
                if start != 0.0 {
                    i.log(
                        ERROR,
                        &format!("start time {start} s: the plant starts at 0 s"),
                    );
                    return ERROR;
                }
                i.state = State::Initialization;
                OK
            },
        )
    }
}

/// `fmi3ExitInitializationMode`: into step mode.
///
/// # Safety
/// `instance` is null or from `fmi3InstantiateCoSimulation`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3ExitInitializationMode(instance: Inst) -> c_int {
    // SAFETY: as the caller promises.
    unsafe {
        with(
            instance,
            "fmi3ExitInitializationMode",
            &[State::Initialization],
            |i| {
                i.state = State::Step;
                OK
            },
        )
    }
}

/// `fmi3Terminate`.
///
/// # Safety
/// `instance` is null or from `fmi3InstantiateCoSimulation`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3Terminate(instance: Inst) -> c_int {
    // SAFETY: as the caller promises.
    unsafe {
        with(instance, "fmi3Terminate", &[State::Step], |i| {
            i.state = State::Terminated;
            OK
        })
    }
}

/// `fmi3Reset`: tick 0 and the start values again.
///
/// # Safety
/// `instance` is null or from `fmi3InstantiateCoSimulation`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3Reset(instance: Inst) -> c_int {
    // SAFETY: as the caller promises.
    unsafe {
        with(instance, "fmi3Reset", &LIVE, |i| match i.core.reset() {
            Ok(()) => {
                i.state = State::Instantiated;
                OK
            }
            Err(e) => {
                i.log(ERROR, &e.0);
                ERROR
            }
        })
    }
}

/// The value references and values of a get or set, checked.
///
/// # Safety
/// `vr` points to `n_vr` references (or is null with `n_vr == 0`).
unsafe fn refs<'a>(
    i: &Instance,
    vr: *const u32,
    n_vr: usize,
    n_values: usize,
) -> Option<&'a [u32]> {
    if n_vr != n_values {
        i.log(
            ERROR,
            &format!("{n_vr} value references but {n_values} values: all are scalars"),
        );
        return None;
    }
    if n_vr == 0 {
        return Some(&[]);
    }
    if vr.is_null() {
        i.log(ERROR, "null value references");
        return None;
    }
    // SAFETY: as the caller promises.
    Some(unsafe { std::slice::from_raw_parts(vr, n_vr) })
}

/// `fmi3Get<T>` for one of the types the variables use.
macro_rules! getter {
    ($fn:ident, $t:ty, $kind:expr, $pat:pat => $x:expr) => {
        #[doc = concat!("`", stringify!($fn), "`.")]
        ///
        /// # Safety
        /// `instance` is null or from `fmi3InstantiateCoSimulation`; the arrays hold `n`.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $fn(
            instance: Inst,
            vr: *const u32,
            n_vr: usize,
            values: *mut $t,
            n_values: usize,
        ) -> c_int {
            // SAFETY: as the caller promises.
            unsafe {
                with(instance, stringify!($fn), &LIVE, |i| {
                    let Some(vrs) = refs(i, vr, n_vr, n_values) else {
                        return ERROR;
                    };
                    if n_vr > 0 && values.is_null() {
                        return ERROR;
                    }
                    for (k, &r) in vrs.iter().enumerate() {
                        match i.core.get(r, $kind) {
                            Ok($pat) => *values.add(k) = $x,
                            Ok(_) => unreachable!("get checks the kind"),
                            Err(e) => {
                                i.log(ERROR, &e.0);
                                return ERROR;
                            }
                        }
                    }
                    OK
                })
            }
        }
    };
}

/// `fmi3Set<T>` for one of the types the variables use.
macro_rules! setter {
    ($fn:ident, $t:ty, $wrap:expr) => {
        #[doc = concat!("`", stringify!($fn), "`.")]
        ///
        /// # Safety
        /// `instance` is null or from `fmi3InstantiateCoSimulation`; the arrays hold `n`.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $fn(
            instance: Inst,
            vr: *const u32,
            n_vr: usize,
            values: *const $t,
            n_values: usize,
        ) -> c_int {
            // SAFETY: as the caller promises.
            unsafe {
                with(instance, stringify!($fn), &LIVE[..3], |i| {
                    let Some(vrs) = refs(i, vr, n_vr, n_values) else {
                        return ERROR;
                    };
                    if n_vr > 0 && values.is_null() {
                        return ERROR;
                    }
                    let before_start = i.state != State::Step;
                    for (k, &r) in vrs.iter().enumerate() {
                        if let Err(e) = i.core.set(r, $wrap(*values.add(k)), before_start) {
                            i.log(ERROR, &e.0);
                            return ERROR;
                        }
                    }
                    OK
                })
            }
        }
    };
}

getter!(fmi3GetFloat64, f64, Kind::Float64, Value::F64(x) => x);
getter!(fmi3GetInt32, i32, Kind::Int32, Value::I32(x) => x);
getter!(fmi3GetBoolean, bool, Kind::Boolean, Value::Bool(x) => x);
setter!(fmi3SetFloat64, f64, Value::F64);
setter!(fmi3SetInt32, i32, Value::I32);
setter!(fmi3SetBoolean, bool, Value::Bool);

/// `fmi3DoStep`: a whole number of plant ticks from the instance's time.
///
/// # Safety
/// `instance` is null or from `fmi3InstantiateCoSimulation`; the out-pointers are valid.
#[unsafe(no_mangle)]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn fmi3DoStep(
    instance: Inst,
    t: f64,
    h: f64,
    _no_set_prior: bool,
    event_handling_needed: *mut bool,
    terminate: *mut bool,
    early_return: *mut bool,
    last_successful_time: *mut f64,
) -> c_int {
    // SAFETY: as the caller promises; each out-pointer is written only when non-null.
    unsafe {
        with(instance, "fmi3DoStep", &[State::Step], |i| {
            let result = i.core.do_step(t, h);
            let put = |p: *mut bool, v: bool| {
                if !p.is_null() {
                    *p = v;
                }
            };
            put(event_handling_needed, false);
            put(early_return, false);
            put(terminate, matches!(result, Ok(StepEnd::Diverged(_))));
            if !last_successful_time.is_null() {
                *last_successful_time = i.core.time();
            }
            match result {
                Ok(StepEnd::Completed) => OK,
                Ok(StepEnd::Diverged(k)) => {
                    i.log(
                        DISCARD,
                        &format!("the model state went non-finite at tick {k}; stopping"),
                    );
                    DISCARD
                }
                Err(e) => {
                    i.log(ERROR, &e.0);
                    ERROR
                }
            }
        })
    }
}
