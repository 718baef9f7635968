//! The offline batch kernels: the sweep ([`batch`]) and the window model ([`rail_lanes`])
//! run over SIMD lanes, one speed per lane, each equal to the scalar model bit for bit.
//!
//! A crate of its own because these kernels are most of the library's machine code (every
//! step inlined, per mode count and instruction set): here they compile beside the rest of
//! the library instead of after it. `collector_hil::offline` re-exports these modules.
//! Imports the model only; no I/O.

// Spelled `crate::model::…` inside, as in the rest of the library.
use collector_hil_model as model;

pub mod batch;
pub mod rail_case;
pub mod rail_lanes;
pub mod window;

/// The instruction set the lane kernels are compiled for on this CPU.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Isa {
    /// x86-64 with AVX-512F.
    #[cfg(target_arch = "x86_64")]
    Avx512,
    /// x86-64 with AVX2 (no AVX-512F).
    #[cfg(target_arch = "x86_64")]
    Avx2,
    /// Any other architecture: the compiler's baseline for the target.
    #[cfg(not(target_arch = "x86_64"))]
    Baseline,
}

/// The kernels this CPU runs; `None` on an x86-64 without AVX2, which takes the scalar path
/// (the same numbers: a lane equals the scalar model bit for bit). A baseline x86-64 copy
/// of every kernel, another copy to compile, would serve only CPUs from before 2013.
pub(crate) fn isa() -> Option<Isa> {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            Some(Isa::Avx512)
        } else if std::arch::is_x86_feature_detected!("avx2") {
            Some(Isa::Avx2)
        } else {
            None
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    Some(Isa::Baseline)
}
