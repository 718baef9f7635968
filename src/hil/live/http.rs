//! The HTTP server under the dashboard and the metrics: hyper (HTTP/1.1) on a one-thread
//! tokio runtime of its own, on a thread kept off the loop's CPU. Every quantity a hostile
//! or stuck client could push is bounded here: header size and read time, body size and
//! read time (by the routes, with [`read_body`]), connections, the Host a request names,
//! and the time a shutdown waits for clients.

use std::convert::Infallible;
use std::future::{Future, poll_fn};
use std::net::SocketAddr;
use std::pin::{Pin, pin};
use std::sync::Arc;
use std::task::Poll;
use std::time::Duration;

use http_body_util::combinators::UnsyncBoxBody;
use http_body_util::{BodyExt, Full, Limited};
use hyper::body::{Body as _, Bytes, Incoming};
use hyper::header::{
    CACHE_CONTROL, CONNECTION, CONTENT_TYPE, HOST, HeaderValue, X_CONTENT_TYPE_OPTIONS,
};
use hyper::{Request, Response, StatusCode};
use hyper_util::rt::{TokioIo, TokioTimer};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::sync::{OwnedSemaphorePermit, Semaphore, watch};

/// Connections served at once per server; more are refused with 503.
pub const MAX_CONNECTIONS: usize = 32;

/// `/events` readers served at once; more are refused with 503.
pub const MAX_EVENT_READERS: usize = 8;

/// Largest request head (request line and headers), bytes; larger gets 431.
pub const MAX_HEADER_BYTES: usize = 16 * 1024;

/// Time a client has to send a whole request head (also the idle time of a kept-alive
/// connection); then the connection is closed.
pub const HEADER_READ_TIMEOUT: Duration = Duration::from_secs(5);

/// Time a client has to send a whole request body; then 408 and the connection is closed.
pub const BODY_READ_TIMEOUT: Duration = Duration::from_secs(5);

/// How long a shutdown lets open requests finish before dropping their connections.
pub const SHUTDOWN_GRACE: Duration = Duration::from_millis(500);

/// Refusals (503 for too many connections) being written at once; past this a connection
/// is closed without a word.
const REFUSALS_IN_FLIGHT: usize = 64;

/// A response body: a whole text or a stream.
pub type Body = UnsyncBoxBody<Bytes, Infallible>;

/// What a route returns.
pub type Reply = Response<Body>;

/// The routes of one server: each request (its Host already checked) with the server's
/// stop signal (true once the server is shutting down; long streams end on it).
pub type Handler = Arc<
    dyn Fn(Request<Incoming>, watch::Receiver<bool>) -> Pin<Box<dyn Future<Output = Reply> + Send>>
        + Send
        + Sync,
>;

/// The bounds of a server; [`Default`] gives the documented numbers.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct HttpLimits {
    /// Host header values accepted besides the bound address (`name` or `name:port`;
    /// without a port, the bound port).
    pub allowed_hosts: Vec<String>,
    /// Connections at once ([`MAX_CONNECTIONS`]).
    pub max_connections: usize,
    /// `/events` readers at once ([`MAX_EVENT_READERS`]).
    pub max_event_readers: usize,
    /// A CPU the server thread must not run on (the loop's `hil.cpu`).
    pub avoid_cpu: Option<usize>,
}

impl Default for HttpLimits {
    fn default() -> HttpLimits {
        HttpLimits {
            allowed_hosts: Vec::new(),
            max_connections: MAX_CONNECTIONS,
            max_event_readers: MAX_EVENT_READERS,
            avoid_cpu: None,
        }
    }
}

/// Why a server could not start.
#[derive(Debug, thiserror::Error)]
pub enum WebError {
    /// Not a loopback address and the config does not allow remote clients.
    #[error(
        "{what} address {addr} is not loopback: set hil.http_allow_remote = true to serve other hosts"
    )]
    NotLoopback {
        /// `dashboard` or `metrics`.
        what: &'static str,
        /// The address asked for.
        addr: SocketAddr,
    },
    /// Binding failed.
    #[error("{what} on {addr}: {problem}")]
    Bind {
        /// `dashboard` or `metrics`.
        what: &'static str,
        /// The address asked for.
        addr: SocketAddr,
        /// The OS's words.
        problem: String,
    },
    /// An allowed host that cannot be a Host header.
    #[error(
        "--http-allow-host `{0}`: expected a host name or address, optionally with :port (e.g. plant.lab:8080)"
    )]
    BadHost(String),
    /// A cap of zero would refuse everything.
    #[error("{what}: {key} must be at least 1")]
    ZeroCap {
        /// `dashboard` or `metrics`.
        what: &'static str,
        /// Which cap.
        key: &'static str,
    },
}

/// The Host header values a server accepts (lower case, with port).
#[derive(Clone, Debug)]
pub struct Hosts {
    names: Vec<String>,
    port: u16,
}

/// Whether a Host value (`name`, `name:port`, `[v6]`, `[v6]:port`) names a port.
fn has_port(host: &str) -> bool {
    host.rsplit_once(':').is_some_and(|(h, p)| {
        !p.is_empty()
            && p.bytes().all(|b| b.is_ascii_digit())
            && (!h.contains(':') || h.ends_with(']'))
    })
}

impl Hosts {
    /// The bound address; for a loopback or unspecified bind also `localhost`,
    /// `127.0.0.1` and `[::1]` (a rebinding page cannot make a browser send those); then
    /// `extra` (without a port, the bound port).
    pub fn new(bound: SocketAddr, extra: &[String]) -> Result<Hosts, WebError> {
        let port = bound.port();
        let mut names = vec![bound.to_string()];
        if bound.ip().is_loopback() || bound.ip().is_unspecified() {
            for h in ["localhost", "127.0.0.1", "[::1]"] {
                names.push(format!("{h}:{port}"));
            }
        }
        for e in extra {
            let e = e.trim().to_ascii_lowercase();
            let bad = e.is_empty()
                || e.bytes()
                    .any(|b| !(b.is_ascii_alphanumeric() || b".-:[]_".contains(&b)));
            if bad {
                return Err(WebError::BadHost(e));
            }
            names.push(if has_port(&e) {
                e
            } else {
                format!("{e}:{port}")
            });
        }
        names.dedup();
        Ok(Hosts { names, port })
    }

    /// Whether a request naming `host` is for this server. Names are compared without
    /// regard to case, and on port 80 a Host without a port names port 80: browsers omit
    /// the scheme's default port (RFC 9110 §7.2), so `http://127.0.0.1/` sends
    /// `Host: 127.0.0.1`.
    pub fn allows(&self, host: &str) -> bool {
        let host = host.to_ascii_lowercase();
        if self.port == 80 && !has_port(&host) {
            return self.names.contains(&format!("{host}:80"));
        }
        self.names.contains(&host)
    }

    /// The accepted values, for the refusal.
    pub fn names(&self) -> &[String] {
        &self.names
    }
}

/// A running HTTP server; dropping it shuts it down: new connections stop at once, open
/// requests get [`SHUTDOWN_GRACE`], then every connection is dropped.
pub struct HttpServer {
    addr: SocketAddr,
    stop: watch::Sender<bool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl HttpServer {
    /// Bind `addr` (loopback unless `allow_remote`) and serve `handler` on a thread named
    /// `what` with a runtime of its own.
    pub fn start(
        addr: SocketAddr,
        allow_remote: bool,
        what: &'static str,
        limits: &HttpLimits,
        handler: Handler,
    ) -> Result<HttpServer, WebError> {
        if !addr.ip().is_loopback() && !allow_remote {
            return Err(WebError::NotLoopback { what, addr });
        }
        if limits.max_connections == 0 {
            return Err(WebError::ZeroCap {
                what,
                key: "max_connections",
            });
        }
        let bind = |e: std::io::Error| WebError::Bind {
            what,
            addr,
            problem: e.to_string(),
        };
        let listener = std::net::TcpListener::bind(addr).map_err(bind)?;
        listener.set_nonblocking(true).map_err(bind)?;
        let bound = listener.local_addr().map_err(bind)?;
        let hosts = Arc::new(Hosts::new(bound, &limits.allowed_hosts)?);
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_io()
            .enable_time()
            .thread_name(format!("{what}-blocking"))
            .build()
            .map_err(bind)?;
        let (stop, stopped) = watch::channel(false);
        let (cap, avoid) = (limits.max_connections, limits.avoid_cpu);
        let thread = std::thread::Builder::new()
            .name(what.into())
            .spawn(move || {
                keep_off_cpu(avoid);
                rt.block_on(serve(listener, hosts, cap, handler, stopped));
                // Whatever is left (a client that never reads, a request waiting on the
                // loop) is dropped, not waited for.
                rt.shutdown_timeout(Duration::from_millis(100));
            })
            .map_err(bind)?;
        Ok(HttpServer {
            addr: bound,
            stop,
            thread: Some(thread),
        })
    }

    /// The bound address (the real port when asked for port 0).
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }
}

impl Drop for HttpServer {
    fn drop(&mut self) {
        let _ = self.stop.send(true);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Move the calling thread off `cpu` (the loop's), keeping the rest of its CPUs.
fn keep_off_cpu(cpu: Option<usize>) {
    let Some(cpu) = cpu.filter(|c| *c < libc::CPU_SETSIZE as usize) else {
        return;
    };
    // SAFETY: cpu_set_t is plain data, the size passed is its own, and CPU_CLR stays in
    // bounds (checked above).
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        let size = std::mem::size_of::<libc::cpu_set_t>();
        if libc::sched_getaffinity(0, size, &mut set) != 0 {
            return;
        }
        libc::CPU_CLR(cpu, &mut set);
        if libc::CPU_COUNT(&set) > 0 {
            let _ = libc::sched_setaffinity(0, size, &set);
        }
    }
}

/// Resolves once the server is stopping (or its owner is gone).
async fn stopped(mut rx: watch::Receiver<bool>) {
    while !*rx.borrow_and_update() {
        if rx.changed().await.is_err() {
            return;
        }
    }
}

async fn serve(
    listener: std::net::TcpListener,
    hosts: Arc<Hosts>,
    cap: usize,
    handler: Handler,
    stop: watch::Receiver<bool>,
) {
    let Ok(listener) = tokio::net::TcpListener::from_std(listener) else {
        return;
    };
    let conns = Arc::new(Semaphore::new(cap));
    let refusals = Arc::new(Semaphore::new(REFUSALS_IN_FLIGHT));
    let mut stopping = pin!(stopped(stop.clone()));
    loop {
        let accepted = poll_fn(|cx| {
            if stopping.as_mut().poll(cx).is_ready() {
                return Poll::Ready(None);
            }
            listener.poll_accept(cx).map(Some)
        })
        .await;
        let Some(accepted) = accepted else { break };
        let Ok((tcp, _)) = accepted else {
            // Out of file descriptors or the like: pause rather than spin.
            tokio::time::sleep(Duration::from_millis(50)).await;
            continue;
        };
        let _ = tcp.set_nodelay(true);
        match conns.clone().try_acquire_owned() {
            Ok(permit) => {
                tokio::spawn(connection(
                    tcp,
                    permit,
                    hosts.clone(),
                    handler.clone(),
                    stop.clone(),
                ));
            }
            Err(_) => {
                if let Ok(p) = refusals.clone().try_acquire_owned() {
                    tokio::spawn(refuse(tcp, p, cap));
                }
            }
        }
    }
    drop(listener);
    // Every permit back means every connection has ended.
    let _ = tokio::time::timeout(SHUTDOWN_GRACE, conns.acquire_many(cap as u32)).await;
}

async fn connection(
    tcp: tokio::net::TcpStream,
    _permit: OwnedSemaphorePermit,
    hosts: Arc<Hosts>,
    handler: Handler,
    stop: watch::Receiver<bool>,
) {
    let svc = {
        let stop = stop.clone();
        hyper::service::service_fn(move |req| {
            let (hosts, handler, stop) = (hosts.clone(), handler.clone(), stop.clone());
            async move { Ok::<_, Infallible>(route(req, &hosts, &handler, stop).await) }
        })
    };
    let mut b = hyper::server::conn::http1::Builder::new();
    b.timer(TokioTimer::new())
        .header_read_timeout(HEADER_READ_TIMEOUT)
        .max_header_size(MAX_HEADER_BYTES)
        .max_buf_size(64 * 1024)
        .max_headers(64);
    let mut conn = pin!(b.serve_connection(TokioIo::new(tcp), svc));
    let mut stopping = pin!(stopped(stop));
    let mut graceful = false;
    poll_fn(|cx| {
        if !graceful && stopping.as_mut().poll(cx).is_ready() {
            conn.as_mut().graceful_shutdown();
            graceful = true;
        }
        conn.as_mut().poll(cx).map(|_| ())
    })
    .await;
}

async fn route(
    req: Request<Incoming>,
    hosts: &Hosts,
    handler: &Handler,
    stop: watch::Receiver<bool>,
) -> Reply {
    // Two Host headers could name two servers, and a proxy in front may route by the
    // other one: RFC 9112 §3.2 requires 400.
    if req.headers().get_all(HOST).iter().nth(1).is_some() {
        let mut r = text(
            StatusCode::BAD_REQUEST,
            "a request must have exactly one Host header\n".into(),
        );
        r.headers_mut()
            .insert(CONNECTION, HeaderValue::from_static("close"));
        return r;
    }
    let host = req.headers().get(HOST).map(|h| h.to_str().unwrap_or("?"));
    let named = match (host, req.uri().authority()) {
        (None, None) => {
            return text(
                StatusCode::BAD_REQUEST,
                "a request must name this server in its Host header\n".into(),
            );
        }
        (Some(h), Some(a)) => vec![h.to_string(), a.to_string()],
        (Some(h), None) => vec![h.to_string()],
        (None, Some(a)) => vec![a.to_string()],
    };
    if let Some(bad) = named.iter().find(|h| !hosts.allows(h)) {
        return text(
            StatusCode::MISDIRECTED_REQUEST,
            format!(
                "Host `{bad}` is not this server (accepted: {}); to reach it under another name, allow that name with --http-allow-host\n",
                hosts.names().join(", ")
            ),
        );
    }
    handler(req, stop).await
}

/// A whole response.
pub fn reply(status: StatusCode, ctype: &'static str, body: impl Into<Bytes>) -> Reply {
    let mut r = Response::new(Full::new(body.into()).boxed_unsync());
    *r.status_mut() = status;
    let h = r.headers_mut();
    h.insert(CONTENT_TYPE, HeaderValue::from_static(ctype));
    h.insert(CACHE_CONTROL, HeaderValue::from_static("no-store"));
    // Every type sent is the true one: a browser must not guess another (a JSON answer
    // run as a script, a text one as a page).
    h.insert(X_CONTENT_TYPE_OPTIONS, HeaderValue::from_static("nosniff"));
    r
}

/// A plain-text response.
pub fn text(status: StatusCode, body: String) -> Reply {
    reply(status, "text/plain; charset=utf-8", body)
}

/// Why a body was not read.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum BodyError {
    /// Larger than allowed (declared or sent).
    #[error("request body larger than {0} bytes")]
    TooLarge(usize),
    /// Not all sent within [`BODY_READ_TIMEOUT`].
    #[error("request body not sent within {0:?}")]
    Timeout(Duration),
    /// The connection failed while reading.
    #[error("request body unreadable: {0}")]
    Broken(String),
}

impl BodyError {
    /// The response for this error (the connection closes after it).
    pub fn reply(&self, ctype: &'static str, body: String) -> Reply {
        let status = match self {
            BodyError::TooLarge(_) => StatusCode::PAYLOAD_TOO_LARGE,
            BodyError::Timeout(_) => StatusCode::REQUEST_TIMEOUT,
            BodyError::Broken(_) => StatusCode::BAD_REQUEST,
        };
        let mut r = reply(status, ctype, body);
        r.headers_mut()
            .insert(CONNECTION, HeaderValue::from_static("close"));
        r
    }
}

/// The whole body of `req`, at most `max` bytes, within [`BODY_READ_TIMEOUT`]; a larger
/// declared length is refused before anything is read.
pub async fn read_body(body: Incoming, max: usize) -> Result<Bytes, BodyError> {
    if body.size_hint().lower() > max as u64 {
        return Err(BodyError::TooLarge(max));
    }
    match tokio::time::timeout(BODY_READ_TIMEOUT, Limited::new(body, max).collect()).await {
        Err(_) => Err(BodyError::Timeout(BODY_READ_TIMEOUT)),
        Ok(Ok(c)) => Ok(c.to_bytes()),
        Ok(Err(e)) if e.is::<http_body_util::LengthLimitError>() => Err(BodyError::TooLarge(max)),
        Ok(Err(e)) => Err(BodyError::Broken(e.to_string())),
    }
}

/// Write a 503 to a connection over the cap, without parsing it: read what has arrived
/// (closing with unread bytes would reset the connection before the client reads the
/// refusal), answer, and close, all within a second.
async fn refuse(mut tcp: tokio::net::TcpStream, _permit: OwnedSemaphorePermit, cap: usize) {
    let body = format!(
        "too many connections to this server (at most {cap} at once); retry when one closes\n"
    );
    let msg = format!(
        "HTTP/1.1 503 Service Unavailable\r\nContent-Type: text/plain; charset=utf-8\r\nContent-Length: {}\r\nRetry-After: 1\r\nConnection: close\r\n\r\n{body}",
        body.len()
    );
    let _ = tokio::time::timeout(Duration::from_secs(1), async {
        let mut buf = [0u8; 4096];
        let _ = tokio::time::timeout(Duration::from_millis(100), tcp.read(&mut buf)).await;
        tcp.write_all(msg.as_bytes()).await?;
        tcp.shutdown().await?;
        while tcp.read(&mut buf).await? > 0 {}
        Ok::<_, std::io::Error>(())
    })
    .await;
}

/// A semaphore of `n` permits, for caps a route enforces itself (`/events` readers).
pub fn cap(n: usize) -> Arc<Semaphore> {
    Arc::new(Semaphore::new(n))
}
