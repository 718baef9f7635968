//! Live operation of a session: which endpoints it serves, starting them, and a live
//! input as a row of the recording's `events.csv`.

use std::sync::Arc;

use tracing::{info, warn};

use crate::hil::live::{self, Live};
use crate::hil::recording::{ConfigSource, EventRow, EventSource};

/// Whether `ctl record-start` may start recordings in a run.
#[derive(Clone, Debug)]
pub enum LiveRecording {
    /// It may, keeping this config in each recording.
    Allowed(ConfigSource),
    /// It may not, for this reason (shown to the client).
    Refused(String),
}

impl Default for LiveRecording {
    fn default() -> LiveRecording {
        LiveRecording::Refused("this run cannot start recordings (no config source)".into())
    }
}

/// Live operation of a run: control socket, dashboard, metrics (each off when `None`).
#[derive(Default)]
pub struct LiveOptions {
    /// The control socket path.
    pub control_socket: Option<std::path::PathBuf>,
    /// The path was asked for explicitly: failing to serve it is an error (else a warning).
    pub control_socket_required: bool,
    /// Dashboard address.
    pub http: Option<std::net::SocketAddr>,
    /// Metrics address.
    pub metrics: Option<std::net::SocketAddr>,
    /// Serve non-loopback addresses (`hil.http_allow_remote`).
    pub allow_remote: bool,
    /// Host names and caps of the dashboard and metrics servers.
    pub http_limits: live::web::HttpLimits,
    /// Validates live parameter changes.
    pub validator: Option<live::Validator>,
    /// The config file, for the status.
    pub config_name: String,
    /// Whether `ctl record-start` may start a recording.
    pub record: LiveRecording,
}

/// Why a live endpoint could not be served.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// The control socket.
    #[error(transparent)]
    Control(#[from] live::control::ControlError),
    /// The dashboard or metrics server.
    #[error(transparent)]
    Web(#[from] live::web::WebError),
}

/// The running endpoints (each stops when dropped).
pub struct LiveServers {
    _control: Option<live::control::ControlServer>,
    _web: Option<live::web::HttpServer>,
    _metrics: Option<live::web::HttpServer>,
}

/// Start the servers `opts` asks for on `hub`; each logs its address.
pub(super) fn serve(opts: &LiveOptions, hub: &Arc<Live>) -> Result<LiveServers, ServeError> {
    let control = match &opts.control_socket {
        None => None,
        Some(p) => match live::control::ControlServer::start(p, hub.clone()) {
            Ok(s) => {
                info!(path = %p.display(), "control socket: {}", p.display());
                Some(s)
            }
            Err(e) if !opts.control_socket_required => {
                warn!("{e}; running without a control socket (set hil.control_socket)");
                None
            }
            Err(e) => return Err(e.into()),
        },
    };
    let web = match opts.http {
        None => None,
        Some(a) => {
            let s = live::web::serve(a, opts.allow_remote, &opts.http_limits, hub.clone())?;
            info!(url = %format_args!("http://{}/", s.addr()), "dashboard: http://{}/", s.addr());
            Some(s)
        }
    };
    let metrics = match opts.metrics {
        None => None,
        Some(a) => {
            let s = live::metrics::serve(a, opts.allow_remote, &opts.http_limits, hub.clone())?;
            info!(url = %format_args!("http://{}/metrics", s.addr()), "metrics: http://{}/metrics", s.addr());
            Some(s)
        }
    };
    Ok(LiveServers {
        _control: control,
        _web: web,
        _metrics: metrics,
    })
}

/// `hub`'s live inputs as `events.csv` rows, from now on.
pub(super) fn event_feed(hub: &Live) -> EventSource {
    let rx = hub.subscribe();
    Box::new(move || rx.try_recv().ok().map(|e| event_row(&e)))
}

/// A live input as a row of the recording's `events.csv`.
pub fn event_row(e: &live::LiveEvent) -> EventRow {
    use live::LiveEventKind as K;
    let (kind, value) = match &e.kind {
        K::Set { key, value } => ("set", format!("{key}={value}")),
        K::SpeedSource { source, speed } => (
            "speed",
            match speed {
                Some(v) => format!("{source} {v:?} m/s"),
                None => source.clone(),
            },
        ),
        K::Mark { label } => ("mark", label.clone()),
        K::RecordStart { dir } => ("record-start", dir.display().to_string()),
        K::RecordStop => ("record-stop", String::new()),
        K::FaultStart { fault, .. } => ("fault-start", fault.clone()),
        K::FaultStop { slot } => (
            "fault-stop",
            slot.map(|s| s.to_string()).unwrap_or_else(|| "all".into()),
        ),
    };
    EventRow {
        tick: e.tick,
        kind: kind.into(),
        value,
    }
}
