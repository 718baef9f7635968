//! The FMI 3.0 functions this co-simulation FMU does not offer (model exchange,
//! scheduled execution, FMU state, derivatives, clocks, the other integer and string
//! types). An importer binds every symbol of the API, so each is here, and refuses.

use std::ffi::{c_int, c_void};

use super::{Inst, refuse};

/// `fmi3X(instance, args…) -> fmi3Status` that logs "not supported" and returns `fmi3Error`.
macro_rules! unsupported {
    ($($name:ident($($arg:ident: $ty:ty),*);)*) => {$(
        #[doc = concat!("`", stringify!($name), "`: not supported (`fmi3Error`).")]
        ///
        /// # Safety
        /// `instance` is null or from `fmi3InstantiateCoSimulation`.
        #[unsafe(no_mangle)]
        #[allow(clippy::too_many_arguments)]
        pub unsafe extern "C" fn $name(instance: Inst, $($arg: $ty),*) -> c_int {
            $(let _ = $arg;)*
            // SAFETY: as the caller promises.
            unsafe { refuse(instance, stringify!($name)) }
        }
    )*};
}

type P = *const c_void;
type M = *mut c_void;

unsupported! {
    fmi3EnterEventMode();
    fmi3EnterStepMode();
    fmi3GetFloat32(vr: P, nvr: usize, v: M, nv: usize);
    fmi3GetInt8(vr: P, nvr: usize, v: M, nv: usize);
    fmi3GetUInt8(vr: P, nvr: usize, v: M, nv: usize);
    fmi3GetInt16(vr: P, nvr: usize, v: M, nv: usize);
    fmi3GetUInt16(vr: P, nvr: usize, v: M, nv: usize);
    fmi3GetUInt32(vr: P, nvr: usize, v: M, nv: usize);
    fmi3GetInt64(vr: P, nvr: usize, v: M, nv: usize);
    fmi3GetUInt64(vr: P, nvr: usize, v: M, nv: usize);
    fmi3GetString(vr: P, nvr: usize, v: M, nv: usize);
    fmi3GetBinary(vr: P, nvr: usize, sizes: M, v: M, nv: usize);
    fmi3GetClock(vr: P, nvr: usize, v: M);
    fmi3SetFloat32(vr: P, nvr: usize, v: P, nv: usize);
    fmi3SetInt8(vr: P, nvr: usize, v: P, nv: usize);
    fmi3SetUInt8(vr: P, nvr: usize, v: P, nv: usize);
    fmi3SetInt16(vr: P, nvr: usize, v: P, nv: usize);
    fmi3SetUInt16(vr: P, nvr: usize, v: P, nv: usize);
    fmi3SetUInt32(vr: P, nvr: usize, v: P, nv: usize);
    fmi3SetInt64(vr: P, nvr: usize, v: P, nv: usize);
    fmi3SetUInt64(vr: P, nvr: usize, v: P, nv: usize);
    fmi3SetString(vr: P, nvr: usize, v: P, nv: usize);
    fmi3SetBinary(vr: P, nvr: usize, sizes: P, v: P, nv: usize);
    fmi3SetClock(vr: P, nvr: usize, v: P);
    fmi3GetNumberOfVariableDependencies(vr: u32, n: M);
    fmi3GetVariableDependencies(vr: u32, e: M, ind: M, ei: M, kinds: M, n: usize);
    fmi3GetFMUState(state: M);
    fmi3SetFMUState(state: M);
    fmi3FreeFMUState(state: M);
    fmi3SerializedFMUStateSize(state: M, size: M);
    fmi3SerializeFMUState(state: M, bytes: M, size: usize);
    fmi3DeserializeFMUState(bytes: P, size: usize, state: M);
    fmi3GetDirectionalDerivative(u: P, nu: usize, k: P, nk: usize, s: P, ns: usize, r: M, nr: usize);
    fmi3GetAdjointDerivative(u: P, nu: usize, k: P, nk: usize, s: P, ns: usize, r: M, nr: usize);
    fmi3EnterConfigurationMode();
    fmi3ExitConfigurationMode();
    fmi3GetIntervalDecimal(vr: P, nvr: usize, i: M, q: M);
    fmi3GetIntervalFraction(vr: P, nvr: usize, c: M, r: M, q: M);
    fmi3GetShiftDecimal(vr: P, nvr: usize, s: M);
    fmi3GetShiftFraction(vr: P, nvr: usize, c: M, r: M);
    fmi3SetIntervalDecimal(vr: P, nvr: usize, i: P);
    fmi3SetIntervalFraction(vr: P, nvr: usize, c: P, r: P);
    fmi3SetShiftDecimal(vr: P, nvr: usize, s: P);
    fmi3SetShiftFraction(vr: P, nvr: usize, c: P, r: P);
    fmi3EvaluateDiscreteStates();
    fmi3UpdateDiscreteStates(a: M, b: M, c: M, d: M, e: M, f: M);
    fmi3EnterContinuousTimeMode();
    fmi3CompletedIntegratorStep(no_set: bool, enter: M, term: M);
    fmi3SetTime(t: f64);
    fmi3SetContinuousStates(x: P, n: usize);
    fmi3GetContinuousStateDerivatives(x: M, n: usize);
    fmi3GetEventIndicators(x: M, n: usize);
    fmi3GetContinuousStates(x: M, n: usize);
    fmi3GetNominalsOfContinuousStates(x: M, n: usize);
    fmi3GetNumberOfEventIndicators(n: M);
    fmi3GetNumberOfContinuousStates(n: M);
    fmi3GetOutputDerivatives(vr: P, nvr: usize, orders: P, v: M, nv: usize);
    fmi3ActivateModelPartition(clock: u32, t: f64);
}

/// `fmi3InstantiateModelExchange`: this FMU is co-simulation only (null).
#[unsafe(no_mangle)]
pub extern "C" fn fmi3InstantiateModelExchange(
    _name: P,
    _token: P,
    _resources: P,
    _visible: bool,
    _logging: bool,
    _env: M,
    _log: P,
) -> Inst {
    std::ptr::null_mut()
}

/// `fmi3InstantiateScheduledExecution`: this FMU is co-simulation only (null).
#[unsafe(no_mangle)]
#[allow(clippy::too_many_arguments)]
pub extern "C" fn fmi3InstantiateScheduledExecution(
    _name: P,
    _token: P,
    _resources: P,
    _visible: bool,
    _logging: bool,
    _env: M,
    _log: P,
    _clock: P,
    _lock: P,
    _unlock: P,
) -> Inst {
    std::ptr::null_mut()
}
