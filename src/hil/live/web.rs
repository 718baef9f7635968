//! The web dashboard: one self-contained page (uPlot vendored, no CDN), live data by
//! Server-Sent Events at ~20 Hz, controls posted as the control socket's JSON requests
//! (the same [`Live::handle`]). Served by [`super::http`] (hyper, bounded) off the loop's
//! thread; loopback only unless the config allows remote clients.

use std::net::SocketAddr;
use std::pin::Pin;
use std::sync::Arc;
use std::task::{Context, Poll};
use std::time::Duration;

use hyper::body::{Bytes, Frame, Incoming};
use hyper::header::{
    CONTENT_SECURITY_POLICY, CONTENT_TYPE, HeaderValue, ORIGIN, X_CONTENT_TYPE_OPTIONS,
    X_FRAME_OPTIONS,
};
use hyper::{Method, Request, StatusCode};
use serde_json::json;
use tokio::sync::{OwnedSemaphorePermit, watch};

use super::http::{Handler, Reply, read_body, reply};
pub use super::http::{HttpLimits, HttpServer, WebError};
use super::{Live, Request as LiveRequest};

/// Interval between SSE updates (~20 Hz).
pub const SSE_INTERVAL: Duration = Duration::from_millis(50);

/// Largest control request body accepted, bytes.
pub const MAX_BODY: usize = 64 * 1024;

const PAGE: &str = include_str!("web/dashboard.html");
const UPLOT_JS: &str = include_str!("web/uPlot.iife.min.js");
const UPLOT_CSS: &str = include_str!("web/uPlot.min.css");
const UPLOT_LICENSE: &str = include_str!("web/uPlot.LICENSE");

fn json_reply(status: StatusCode, v: serde_json::Value) -> Reply {
    reply(status, "application/json", v.to_string())
}

fn refusal(status: StatusCode, error: &str) -> Reply {
    json_reply(status, json!({"ok": false, "error": error}))
}

/// A control POST must be JSON (a cross-site form cannot send that without a preflight
/// this server never answers) and, if the browser names an origin, come from this host
/// (the Host itself is checked for every request by the server).
fn same_origin(req: &Request<Incoming>) -> bool {
    let h = req.headers();
    let get = |n| {
        h.get(n)
            .and_then(|v: &hyper::header::HeaderValue| v.to_str().ok())
    };
    let json = get(CONTENT_TYPE).is_some_and(|c| c.starts_with("application/json"));
    let origin_ok = match (get(ORIGIN), get(hyper::header::HOST)) {
        (None, _) => true,
        (Some(o), Some(host)) => o.strip_prefix("http://").is_some_and(|rest| rest == host),
        (Some(_), None) => false,
    };
    json && origin_ok
}

async fn control(req: Request<Incoming>, live: Arc<Live>) -> Reply {
    if !same_origin(&req) {
        return refusal(
            StatusCode::FORBIDDEN,
            "control requests must be JSON from this page",
        );
    }
    let body = match read_body(req.into_body(), MAX_BODY).await {
        Ok(b) => b,
        Err(e) => {
            return e.reply(
                "application/json",
                json!({"ok": false, "error": e.to_string()}).to_string(),
            );
        }
    };
    // The handler may wait for the loop (a tick or two, at most REQUEST_TIMEOUT): off the
    // runtime's only thread.
    let answer =
        tokio::task::spawn_blocking(move || match serde_json::from_slice::<LiveRequest>(&body) {
            Ok(r) => live.handle(&r),
            Err(e) => json!({"ok": false, "error": format!("bad request: {e}")}),
        })
        .await;
    match answer {
        Ok(v) => json_reply(StatusCode::OK, v),
        Err(_) => refusal(
            StatusCode::INTERNAL_SERVER_ERROR,
            "the request was cancelled",
        ),
    }
}

/// Serve the dashboard on `addr`.
pub fn serve(
    addr: SocketAddr,
    allow_remote: bool,
    limits: &HttpLimits,
    live: Arc<Live>,
) -> Result<HttpServer, WebError> {
    if limits.max_event_readers == 0 {
        return Err(WebError::ZeroCap {
            what: "dashboard",
            key: "max_event_readers",
        });
    }
    let readers = super::http::cap(limits.max_event_readers);
    let max_readers = limits.max_event_readers;
    let handler: Handler = Arc::new(move |req: Request<Incoming>, stop: watch::Receiver<bool>| {
        let (live, readers) = (live.clone(), readers.clone());
        Box::pin(async move {
            let text = |ctype, body: &'static str| reply(StatusCode::OK, ctype, body);
            match (req.method(), req.uri().path()) {
                (&Method::GET, "/") => page(),
                (&Method::GET, "/uPlot.min.js") => text("text/javascript; charset=utf-8", UPLOT_JS),
                (&Method::GET, "/uPlot.min.css") => text("text/css; charset=utf-8", UPLOT_CSS),
                (&Method::GET, "/uPlot.LICENSE") => {
                    text("text/plain; charset=utf-8", UPLOT_LICENSE)
                }
                (&Method::GET, "/api/status") => json_reply(StatusCode::OK, live.status()),
                (&Method::GET, "/api/stats") => json_reply(StatusCode::OK, live.statistics()),
                (&Method::GET, "/events") => match readers.try_acquire_owned() {
                    Ok(permit) => events(live, stop, permit),
                    Err(_) => reply(
                        StatusCode::SERVICE_UNAVAILABLE,
                        "text/plain; charset=utf-8",
                        format!(
                            "too many /events readers (at most {max_readers} at once); close another dashboard tab\n"
                        ),
                    ),
                },
                (&Method::POST, "/api/control") => control(req, live).await,
                _ => reply(
                    StatusCode::NOT_FOUND,
                    "text/plain; charset=utf-8",
                    "not found\n",
                ),
            }
        })
    });
    HttpServer::start(addr, allow_remote, "dashboard", limits, handler)
}

/// The page, never inside another site's frame: its buttons act on the plant, and a
/// framing page could overlay them (clickjacking). The CSP says only that (and forbids
/// `<base>` and plugins): the page's own script and style are inline, so a script-src or
/// style-src would have to list them.
fn page() -> Reply {
    let mut r = reply(StatusCode::OK, "text/html; charset=utf-8", PAGE);
    let h = r.headers_mut();
    h.insert(X_FRAME_OPTIONS, HeaderValue::from_static("DENY"));
    h.insert(CONTENT_SECURITY_POLICY, HeaderValue::from_static(CSP));
    r
}

/// The page's Content-Security-Policy.
const CSP: &str = "frame-ancestors 'none'; base-uri 'none'; object-src 'none'";

fn events(live: Arc<Live>, stop: watch::Receiver<bool>, permit: OwnedSemaphorePermit) -> Reply {
    let mut tick = tokio::time::interval(SSE_INTERVAL);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    let body = Events {
        live,
        tick,
        last: 0,
        stop,
        _permit: permit,
    };
    let mut r = hyper::Response::new(http_body_util::BodyExt::boxed_unsync(body));
    let h = r.headers_mut();
    h.insert(
        CONTENT_TYPE,
        hyper::header::HeaderValue::from_static("text/event-stream"),
    );
    h.insert(
        hyper::header::CACHE_CONTROL,
        hyper::header::HeaderValue::from_static("no-store"),
    );
    h.insert(X_CONTENT_TYPE_OPTIONS, HeaderValue::from_static("nosniff"));
    r
}

/// One SSE client's stream; it holds a reader permit until the client goes, and ends when
/// the server stops. Polled only when the connection can take more, so a client that does
/// not read costs nothing but its slot.
struct Events {
    live: Arc<Live>,
    tick: tokio::time::Interval,
    last: u64,
    stop: watch::Receiver<bool>,
    _permit: OwnedSemaphorePermit,
}

impl hyper::body::Body for Events {
    type Data = Bytes;
    type Error = std::convert::Infallible;

    fn poll_frame(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
    ) -> Poll<Option<Result<Frame<Bytes>, Self::Error>>> {
        let this = self.get_mut();
        if *this.stop.borrow() {
            return Poll::Ready(None);
        }
        if this.tick.poll_tick(cx).is_pending() {
            return Poll::Pending;
        }
        let msg = event(&this.live, &mut this.last);
        Poll::Ready(Some(Ok(Frame::data(Bytes::from(msg)))))
    }
}

/// One SSE event: the samples since `last` (which moves on), the status and the counters,
/// as one `data:` JSON line.
fn event(live: &Live, last: &mut u64) -> String {
    let samples = live.history().since(*last);
    if let Some(s) = samples.last() {
        *last = s.tick;
    }
    let cols = |f: &dyn Fn(&super::Sample) -> f64| samples.iter().map(f).collect::<Vec<f64>>();
    let rate = live.info().rate_hz;
    let msg = json!({
        "t": cols(&|s| s.tick as f64 / rate),
        "disp_mm": cols(&|s| s.collector_disp * 1e3),
        "upper_n": cols(&|s| s.brush_pressure[0]),
        "lower_n": cols(&|s| s.brush_pressure[1]),
        "commanded_n": cols(&|s| s.commanded_force),
        "applied_n": cols(&|s| s.applied_force),
        "speed_kmh": cols(&|s| s.speed * 3.6),
        "latency_us": cols(&|s| s.latency_ns as f64 / 1e3),
        "compute_us": cols(&|s| s.compute_ns as f64 / 1e3),
        "status": live.status(),
        "stats": live.statistics(),
    });
    format!("data: {msg}\n\n")
}
