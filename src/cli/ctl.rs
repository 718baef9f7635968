//! The `ctl` client of the control socket.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Args, Subcommand};

use collector_hil::config::Config;
use collector_hil::hil::live::Request;
use collector_hil::hil::live::control;

/// Arguments of `ctl`.
#[derive(Args)]
pub struct CtlArgs {
    /// Control socket (default: hil.control_socket of --config, else
    /// $XDG_RUNTIME_DIR/collector-hil/control.sock or /run/collector-hil/control.sock).
    #[arg(long)]
    pub socket: Option<PathBuf>,
    /// Take the socket path from this config's hil.control_socket.
    #[arg(long, short)]
    pub config: Option<PathBuf>,
    /// Print the reply as JSON (one object).
    #[arg(long)]
    pub json: bool,
    #[command(subcommand)]
    pub request: CtlRequest,
}

/// One control request (see docs/control.md).
#[derive(Subcommand)]
pub enum CtlRequest {
    /// Tick, time, speed and its source, state, live overrides.
    Status,
    /// Counters (frames per message, rejections per reason, …) and timing percentiles.
    Stats,
    /// Switch the speed source: config, bus, or constant (hold the current speed).
    SpeedSource {
        /// config | bus | constant
        source: String,
    },
    /// Run at a constant speed, e.g. "120 km/h".
    SetSpeed {
        /// Speed with its unit.
        speed: String,
    },
    /// Change a plant parameter between ticks, validated like the config: KEY=VALUE.
    Set {
        /// e.g. collector.damping_ratio=0.1 or 'collector.preload=120 lbf'
        assignment: String,
    },
    /// Start a recording (into DIR, or the recorder's default).
    RecordStart {
        /// Folder.
        dir: Option<PathBuf>,
    },
    /// Stop the recording.
    RecordStop,
    /// Mark an event in the recording.
    Mark {
        /// Free text.
        label: String,
    },
    /// Start or stop a fault (docs/faults.md).
    Fault {
        #[command(subcommand)]
        action: FaultAction,
    },
    /// The run's faults: active ones and every one known (timeline and live), with ids.
    Faults,
}

/// `ctl fault …`.
#[derive(Subcommand)]
pub enum FaultAction {
    /// Start a fault at the next tick, e.g. 'drop message=PlantMotion for=500ms'.
    Start {
        /// The `--fault` text form, without `at`/`at_tick`.
        spec: String,
    },
    /// Stop the fault with this id (see `ctl faults`), or `all`.
    Stop {
        /// Fault id or `all`.
        id: String,
    },
}

/// `ctl`: one request, the reply printed for people (or as JSON); a refusal exits 2.
pub fn ctl(args: CtlArgs) -> Result<()> {
    let path = match (args.socket, args.config) {
        (Some(s), _) => s,
        (None, Some(c)) => Config::load(&c)?
            .hil
            .control_socket
            .path()
            .context("that config has hil.control_socket = \"off\"")?,
        (None, None) => control::default_path(),
    };
    let req = match args.request {
        CtlRequest::Status => Request::Status,
        CtlRequest::Stats => Request::Stats,
        CtlRequest::SpeedSource { source } => Request::SpeedSource { source },
        CtlRequest::SetSpeed { speed } => Request::SetSpeed { speed },
        CtlRequest::Set { assignment } => {
            let (key, value) = assignment
                .split_once('=')
                .with_context(|| format!("`{assignment}`: expected KEY=VALUE"))?;
            Request::Set {
                key: key.trim().to_string(),
                value: value.trim().to_string(),
            }
        }
        CtlRequest::RecordStart { dir } => Request::RecordStart { dir },
        CtlRequest::RecordStop => Request::RecordStop,
        CtlRequest::Mark { label } => Request::Mark { label },
        CtlRequest::Fault {
            action: FaultAction::Start { spec },
        } => Request::FaultStart { spec },
        CtlRequest::Fault {
            action: FaultAction::Stop { id },
        } => match id.as_str() {
            "all" => Request::FaultStop {
                id: None,
                all: true,
            },
            n => Request::FaultStop {
                id: Some(n.parse().with_context(|| {
                    format!("fault id `{n}`: expected a fault's id (0..=255) or `all`")
                })?),
                all: false,
            },
        },
        CtlRequest::Faults => Request::Faults,
    };
    let reply = control::send(&path, &req, std::time::Duration::from_secs(5))?;
    // Only now: a plant that hangs up during the request is reported as an error (EPIPE)
    // rather than ending `ctl` without a word; the socket is done with before printing.
    super::die_on_closed_stdout();
    let refused = reply["ok"] != serde_json::json!(true);
    // A refusal's reason goes to stderr with the exit status, where scripts look for it;
    // `--json` still prints the whole reply on stdout for the machine reading it.
    if args.json {
        println!("{reply}");
    } else if !refused {
        print!("{}", control::human(&reply));
    }
    if refused {
        let reason = reply["error"].as_str().unwrap_or("no reason given");
        anyhow::bail!("the plant refused the request: {reason}");
    }
    Ok(())
}
