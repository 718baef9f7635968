//! `modelDescription.xml` (FMI 3.0, co-simulation) for a config's plant.

use std::fmt::Write;

use super::vars::{Kind, Role, UNITS, Value, Variable};

/// The shared library's name inside the FMU (`binaries/x86_64-linux/<it>.so`).
pub const MODEL_IDENTIFIER: &str = "collector_hil_fmu";

/// An `xs:double` for `x`, round-trip exact (`INF`, `-INF`, `NaN` as XML Schema spells them).
pub fn xml_double(x: f64) -> String {
    if x.is_nan() {
        "NaN".into()
    } else if x.is_infinite() {
        if x > 0.0 { "INF" } else { "-INF" }.into()
    } else {
        format!("{x:?}")
    }
}

/// `s` with the five XML specials escaped (attribute-safe).
pub fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            // Control characters are not allowed in XML 1.0 at all.
            c if (c as u32) < 0x20 && !matches!(c, '\t' | '\n' | '\r') => out.push(' '),
            c => out.push(c),
        }
    }
    out
}

fn value_text(v: Value) -> String {
    match v {
        Value::F64(x) => xml_double(x),
        Value::I32(i) => i.to_string(),
        Value::Bool(b) => b.to_string(),
    }
}

/// What the description says about the run beyond the variables.
pub struct Experiment<'a> {
    /// The model's description (the config's `description`).
    pub description: &'a str,
    /// The instantiation token.
    pub token: &'a str,
    /// The plant tick, s.
    pub step: f64,
    /// Default stop time, s.
    pub stop: f64,
}

fn element(x: &mut String, v: &Variable) {
    let tag = match v.kind {
        Kind::Float64 => "Float64",
        Kind::Int32 => "Int32",
        Kind::Boolean => "Boolean",
    };
    let (causality, variability) = match v.role {
        Role::Time => ("independent", "continuous"),
        Role::Input(_) if v.kind == Kind::Float64 => ("input", "continuous"),
        Role::Input(_) => ("input", "discrete"),
        Role::Output(_) | Role::Can(..) if v.kind == Kind::Float64 => ("output", "continuous"),
        Role::Output(_) | Role::Can(..) => ("output", "discrete"),
        Role::Parameter(_) => ("parameter", "fixed"),
    };
    let _ = write!(
        x,
        "    <{tag} name=\"{}\" valueReference=\"{}\" description=\"{}\" causality=\"{causality}\" \
         variability=\"{variability}\"",
        escape(&v.name),
        v.vr,
        escape(&v.description)
    );
    if !v.unit.is_empty() {
        let _ = write!(x, " unit=\"{}\"", escape(v.unit));
    }
    if let Some(s) = v.start {
        let _ = write!(x, " start=\"{}\"", value_text(s));
    }
    x.push_str("/>\n");
}

/// The model description for `vars`.
pub fn model_description(vars: &[Variable], e: &Experiment) -> String {
    let mut x = String::new();
    x.push_str("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    let _ = writeln!(
        x,
        "<fmiModelDescription fmiVersion=\"3.0\" modelName=\"collector-hil plant\" \
         description=\"{}\" generationTool=\"collector-hil {}\" instantiationToken=\"{}\" \
         variableNamingConvention=\"structured\">",
        escape(e.description),
        env!("CARGO_PKG_VERSION"),
        escape(e.token)
    );
    let _ = writeln!(
        x,
        "  <CoSimulation modelIdentifier=\"{MODEL_IDENTIFIER}\" \
         canHandleVariableCommunicationStepSize=\"true\" fixedInternalStepSize=\"{}\" \
         canBeInstantiatedOnlyOncePerProcess=\"false\" canGetAndSetFMUState=\"false\" \
         canSerializeFMUState=\"false\" hasEventMode=\"false\" \
         providesIntermediateUpdate=\"false\"/>",
        xml_double(e.step)
    );
    x.push_str("  <UnitDefinitions>\n");
    let bases = ["kg", "m", "s", "rad"];
    for (name, exps, factor) in UNITS {
        let _ = write!(x, "    <Unit name=\"{}\"><BaseUnit", escape(name));
        for (b, p) in bases.iter().zip(exps) {
            if p != 0 {
                let _ = write!(x, " {b}=\"{p}\"");
            }
        }
        if factor != 1.0 {
            let _ = write!(x, " factor=\"{}\"", xml_double(factor));
        }
        x.push_str("/></Unit>\n");
    }
    x.push_str("  </UnitDefinitions>\n");
    let _ = writeln!(
        x,
        "  <DefaultExperiment startTime=\"0.0\" stopTime=\"{}\" stepSize=\"{}\"/>",
        xml_double(e.stop),
        xml_double(e.step)
    );
    x.push_str("  <ModelVariables>\n");
    for v in vars {
        element(&mut x, v);
    }
    x.push_str("  </ModelVariables>\n  <ModelStructure>\n");
    let outputs = || {
        vars.iter()
            .filter(|v| matches!(v.role, Role::Output(_) | Role::Can(..)))
    };
    for v in outputs() {
        let _ = writeln!(x, "    <Output valueReference=\"{}\"/>", v.vr);
    }
    for v in outputs() {
        let _ = writeln!(x, "    <InitialUnknown valueReference=\"{}\"/>", v.vr);
    }
    x.push_str("  </ModelStructure>\n</fmiModelDescription>\n");
    x
}
