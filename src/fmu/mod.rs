//! The plant as an FMI 3.0 co-simulation FMU: the variable table, the model description,
//! the resources an FMU carries, and the instance the shared library (`fmu/`) wraps in
//! the C API. See docs/fmu.md.

mod instance;
mod resources;
mod vars;
mod xml;

pub use instance::{FmuError, FmuPlant, MAX_STEP_TICKS, StepEnd};
pub use resources::{CONFIG_FILE, MAX_RESOURCE_BYTES, OVERRIDES_FILE, ResourceError, Resources};
pub use vars::{CAN_MESSAGES, Input, Kind, Output, Role, UNITS, Value, Variable, variables};
pub use xml::{Experiment, MODEL_IDENTIFIER, escape, model_description, xml_double};

/// The model description of the FMU for `resources` (validated in `dir`, where its data
/// files are): the same variables an instance made from them answers for.
pub fn describe(resources: &Resources, dir: &std::path::Path) -> Result<String, FmuError> {
    let cfg = resources.load(dir).map_err(|e| FmuError(e.to_string()))?;
    let plant = FmuPlant::new(&cfg)?;
    let stop = cfg.run.duration.unwrap_or(10.0);
    Ok(model_description(
        plant.variables(),
        &Experiment {
            description: &cfg.description,
            token: &resources.token(),
            step: plant.tick_period(),
            stop,
        },
    ))
}
