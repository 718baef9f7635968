//! `fmu`: the plant of a config as an FMI 3.0 co-simulation FMU (docs/fmu.md).

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::Args;

use collector_hil::fmu::{CONFIG_FILE, MODEL_IDENTIFIER, OVERRIDES_FILE, Resources, describe};
use collector_hil::report::output::write_atomically;

use super::args::{ConfigArgs, check_out_file};

/// Arguments of `fmu`.
#[derive(Args)]
pub struct FmuArgs {
    #[command(flatten)]
    pub config: ConfigArgs,
    /// The .fmu to write.
    #[arg(long, short, default_value = "plant.fmu")]
    pub output: PathBuf,
    /// The FMU's shared library (default: libcollector_hil_fmu.so beside this program,
    /// built by `cargo build --release -p collector-hil-fmu`).
    #[arg(long, value_name = "PATH")]
    pub library: Option<PathBuf>,
}

/// The library's file name as cargo builds it.
const LIBRARY_FILE: &str = "libcollector_hil_fmu.so";

/// The shared library to pack: `--library`, else beside the running program.
fn library(given: Option<PathBuf>) -> Result<(PathBuf, Vec<u8>)> {
    let path = match given {
        Some(p) => p,
        None => std::env::current_exe()
            .context("finding this program's folder (to find the FMU library beside it)")?
            .with_file_name(LIBRARY_FILE),
    };
    let bytes = std::fs::read(&path).map_err(|e| {
        anyhow::anyhow!(
            "the FMU library {}: {e}; build it with `cargo build --release -p \
             collector-hil-fmu` (it lands beside target/release/collector-hil), or give \
             --library PATH",
            path.display()
        )
    })?;
    let is_ours = bytes.starts_with(b"\x7fELF")
        && bytes
            .windows(b"fmi3InstantiateCoSimulation".len())
            .any(|w| w == b"fmi3InstantiateCoSimulation");
    if !is_ours {
        bail!(
            "{} is not an FMI 3.0 shared library (no ELF header or no \
             fmi3InstantiateCoSimulation); give the one `cargo build --release -p \
             collector-hil-fmu` builds",
            path.display()
        );
    }
    Ok((path, bytes))
}

/// Write the resources into `dir` (to validate and describe them as the FMU will).
fn write_resources(res: &Resources, dir: &Path) -> std::io::Result<()> {
    std::fs::write(dir.join(CONFIG_FILE), &res.config)?;
    std::fs::write(dir.join(OVERRIDES_FILE), res.overrides_json())?;
    for (name, bytes) in &res.inputs {
        std::fs::write(dir.join(name), bytes)?;
    }
    Ok(())
}

/// The .fmu's bytes: a zip of the description, the library and the resources.
fn pack(xml: &str, lib: &[u8], res: &Resources) -> zip::result::ZipResult<Vec<u8>> {
    let mut z = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
    // Stored: no compression crate to build; the library is most of the bytes.
    let file = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Stored)
        .unix_permissions(0o644);
    let mut put = |name: &str, bytes: &[u8]| -> zip::result::ZipResult<()> {
        z.start_file(name, file)?;
        z.write_all(bytes)?;
        Ok(())
    };
    put("modelDescription.xml", xml.as_bytes())?;
    put(&format!("binaries/x86_64-linux/{MODEL_IDENTIFIER}.so"), lib)?;
    put(&format!("resources/{CONFIG_FILE}"), res.config.as_bytes())?;
    put(
        &format!("resources/{OVERRIDES_FILE}"),
        res.overrides_json().as_bytes(),
    )?;
    for (name, bytes) in &res.inputs {
        put(&format!("resources/{name}"), bytes)?;
    }
    Ok(z.finish()?.into_inner())
}

/// `fmu`.
pub fn fmu(args: FmuArgs) -> Result<()> {
    if !cfg!(all(target_os = "linux", target_arch = "x86_64")) {
        bail!("the FMU is packed for x86_64-linux only, and this is not it");
    }
    let cfg = args.config.load()?;
    check_out_file(&args.output)?;
    let (lib_path, lib) = library(args.library)?;
    let res = Resources::from_config(&cfg);
    let dir = tempfile::tempdir().context("a temporary folder for the FMU's resources")?;
    write_resources(&res, dir.path()).context("writing the FMU's resources")?;
    // The same validation and variable table the FMU runs at instantiation.
    let xml = describe(&res, dir.path())
        .map_err(|e| anyhow::anyhow!("the FMU's resources do not validate: {e}"))?;
    let bytes = pack(&xml, &lib, &res).context("packing the FMU")?;
    write_atomically(&args.output, |w| w.write_all(&bytes))
        .with_context(|| format!("writing {}", args.output.display()))?;
    let count = |c: &str| xml.matches(&format!("causality=\"{c}\"")).count();
    println!(
        "wrote {} ({} bytes): FMI 3.0 co-simulation, {} inputs, {} outputs, {} parameters, \
         step {} s; library {}",
        args.output.display(),
        bytes.len(),
        count("input"),
        count("output"),
        count("parameter"),
        cfg.hil.integration.dt,
        lib_path.display()
    );
    Ok(())
}
