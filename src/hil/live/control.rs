//! The control socket: a Unix stream socket, owner-only (mode 0600), one JSON object per
//! line each way (see docs/control.md). A thread accepts; each connection gets a thread
//! that reads a request line, asks [`Live::handle`], and writes the reply line.

use std::io::{BufRead, BufReader, Read, Write};
use std::os::unix::fs::{FileTypeExt, MetadataExt, PermissionsExt};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Duration;

use serde_json::{Value, json};

use super::{Live, Request};

/// Longest request line accepted, bytes.
pub const MAX_LINE: usize = 64 * 1024;

/// Control connections served at once; one more gets an error line and is closed.
pub const MAX_CONNECTIONS: usize = 16;

/// Why the socket could not be served.
#[derive(Debug, thiserror::Error)]
pub enum ControlError {
    /// Creating the folder, binding or setting the mode failed.
    #[error("control socket {path}: {cause}")]
    Io {
        /// The socket path.
        path: PathBuf,
        /// The OS error (not a `source`: printed once, here).
        cause: std::io::Error,
    },
    /// Another plant answers on this path.
    #[error("control socket {0}: another collector-hil is serving it")]
    InUse(PathBuf),
    /// Something that is not a socket is in the way; it is left alone.
    #[error(
        "control socket {path}: that path is {what}, not a socket; refusing to replace it (choose another hil.control_socket / --control-socket)"
    )]
    NotASocket {
        /// The path.
        path: PathBuf,
        /// What is there, e.g. `a regular file`.
        what: &'static str,
    },
}

fn describe(t: std::fs::FileType) -> &'static str {
    if t.is_file() {
        "a regular file"
    } else if t.is_dir() {
        "a directory"
    } else if t.is_symlink() {
        "a symbolic link"
    } else if t.is_fifo() {
        "a FIFO"
    } else if t.is_block_device() || t.is_char_device() {
        "a device"
    } else {
        "not a socket"
    }
}

/// Where the control socket goes (`hil.control_socket`).
#[derive(Clone, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub enum SocketSetting {
    /// [`default_path`]; failing to serve it is a warning.
    #[default]
    Default,
    /// This path; failing to serve it is an error.
    Path(PathBuf),
    /// No control socket (`"off"`).
    Off,
}

impl SocketSetting {
    /// The path to serve or connect to, if any.
    pub fn path(&self) -> Option<PathBuf> {
        match self {
            SocketSetting::Default => Some(default_path()),
            SocketSetting::Path(p) => Some(p.clone()),
            SocketSetting::Off => None,
        }
    }
}

/// The default socket: `$XDG_RUNTIME_DIR/collector-hil/control.sock`, else
/// `/run/collector-hil/control.sock`.
pub fn default_path() -> PathBuf {
    match std::env::var_os("XDG_RUNTIME_DIR") {
        Some(d) if !d.is_empty() => PathBuf::from(d).join("collector-hil/control.sock"),
        _ => PathBuf::from("/run/collector-hil/control.sock"),
    }
}

/// A serving control socket; the file is removed when it is dropped, if it is still the
/// one bound here.
pub struct ControlServer {
    path: PathBuf,
    /// Device and inode of the socket file bound: at exit the path may name another
    /// plant's socket (ours was removed and the path bound again) or anything else.
    bound: (u64, u64),
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl ControlServer {
    /// Bind `path` (mode 0600; a missing parent folder is created with mode 0700) and serve.
    /// A stale socket (nobody listens) is replaced; a live one, or anything that is not a
    /// socket, is refused and left alone.
    pub fn start(path: &Path, live: Arc<Live>) -> Result<ControlServer, ControlError> {
        let io = |source| ControlError::Io {
            path: path.to_path_buf(),
            cause: source,
        };
        if let Some(dir) = path.parent()
            && !dir.as_os_str().is_empty()
            && !dir.exists()
        {
            std::fs::create_dir_all(dir).map_err(io)?;
            std::fs::set_permissions(dir, std::fs::Permissions::from_mode(0o700)).map_err(io)?;
        }
        match std::fs::symlink_metadata(path) {
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(io(e)),
            Ok(m) if !m.file_type().is_socket() => {
                return Err(ControlError::NotASocket {
                    path: path.to_path_buf(),
                    what: describe(m.file_type()),
                });
            }
            // Only a socket nobody listens on is stale; any other answer leaves it alone.
            Ok(_) => match UnixStream::connect(path) {
                Ok(_) => return Err(ControlError::InUse(path.to_path_buf())),
                Err(e) if e.kind() == std::io::ErrorKind::ConnectionRefused => {
                    std::fs::remove_file(path).map_err(io)?;
                }
                Err(e) => return Err(io(e)),
            },
        }
        let listener = UnixListener::bind(path).map_err(io)?;
        let meta = std::fs::symlink_metadata(path).map_err(io)?;
        let bound = (meta.dev(), meta.ino());
        // Before anyone can have connected in practice, and checked: owner-only.
        std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o600)).map_err(io)?;
        listener.set_nonblocking(true).map_err(io)?;
        let stop = Arc::new(AtomicBool::new(false));
        let thread = {
            let stop = stop.clone();
            std::thread::Builder::new()
                .name("control".into())
                .spawn(move || accept_loop(listener, live, stop))
                .map_err(io)?
        };
        Ok(ControlServer {
            path: path.to_path_buf(),
            bound,
            stop,
            thread: Some(thread),
        })
    }

    /// The socket path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Whether the path still names the socket bound here (same device and inode).
    fn still_ours(&self) -> bool {
        std::fs::symlink_metadata(&self.path)
            .is_ok_and(|m| m.file_type().is_socket() && (m.dev(), m.ino()) == self.bound)
    }
}

impl Drop for ControlServer {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        let ours = self.still_ours();
        // Wake the accept loop out of its wait at once (without it, within ACCEPT_WAIT_MS);
        // never through a path that is now another plant's socket.
        if ours {
            let _ = UnixStream::connect(&self.path);
        }
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        // Checked again after the join: only our own socket file is removed, never one
        // another plant bound there since, nor a file someone put in its place.
        if ours && self.still_ours() {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

/// Gives a connection slot back when its thread ends.
struct Slot(Arc<AtomicUsize>);

impl Drop for Slot {
    fn drop(&mut self) {
        self.0.fetch_sub(1, Ordering::Relaxed);
    }
}

/// Longest wait of the accept loop for a connection before it looks at its stop flag.
/// It waits in poll(2), so an idle socket costs no wake-ups (a 20 ms sleep-and-retry
/// cost `run` 50 a second, 0.2 % of a core on the build machine).
const ACCEPT_WAIT_MS: libc::c_int = 500;

/// Wait until `listener` has a connection to accept, an error, or `ACCEPT_WAIT_MS`.
fn wait_readable(listener: &UnixListener) {
    use std::os::fd::AsRawFd;
    let mut p = libc::pollfd {
        fd: listener.as_raw_fd(),
        events: libc::POLLIN,
        revents: 0,
    };
    // SAFETY: one valid pollfd for the listener's open descriptor.
    let r = unsafe { libc::poll(&mut p, 1, ACCEPT_WAIT_MS) };
    if r < 0 {
        // EINTR or worse: do not spin on it.
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn accept_loop(listener: UnixListener, live: Arc<Live>, stop: Arc<AtomicBool>) {
    let open = Arc::new(AtomicUsize::new(0));
    while !stop.load(Ordering::Relaxed) {
        match listener.accept() {
            Ok((mut stream, _)) => {
                if open.fetch_add(1, Ordering::Relaxed) >= MAX_CONNECTIONS {
                    open.fetch_sub(1, Ordering::Relaxed);
                    // Unread request bytes do not reset a Unix socket: the client reads this.
                    let _ = stream.set_nonblocking(true);
                    let _ = writeln!(
                        stream,
                        "{}",
                        json!({"ok": false, "error": format!("too many control connections (at most {MAX_CONNECTIONS} at once); close one and retry")})
                    );
                    continue;
                }
                let (live, slot) = (live.clone(), Slot(open.clone()));
                let _ = std::thread::Builder::new()
                    .name("control-conn".into())
                    .spawn(move || {
                        let _slot = slot;
                        serve(stream, &live)
                    });
            }
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => wait_readable(&listener),
            Err(_) => std::thread::sleep(Duration::from_millis(20)),
        }
    }
}

/// Parse one request line and answer it.
pub fn answer(live: &Live, line: &str) -> Value {
    match serde_json::from_str::<Request>(line) {
        Ok(req) => live.handle(&req),
        Err(e) => json!({"ok": false, "error": format!("bad request: {e}")}),
    }
}

fn serve(stream: UnixStream, live: &Live) {
    let _ = stream.set_nonblocking(false);
    let Ok(mut out) = stream.try_clone() else {
        return;
    };
    let mut reader = BufReader::new(stream);
    loop {
        let mut line = String::new();
        match (&mut reader).take(MAX_LINE as u64 + 1).read_line(&mut line) {
            Ok(0) | Err(_) => return,
            Ok(_) => {}
        }
        let reply = if line.len() > MAX_LINE {
            json!({"ok": false, "error": format!("request longer than {MAX_LINE} bytes")})
        } else if line.trim().is_empty() {
            continue;
        } else {
            answer(live, line.trim())
        };
        if writeln!(out, "{reply}").is_err() {
            return;
        }
        if line.len() > MAX_LINE {
            return;
        }
    }
}

/// Why a client request failed.
#[derive(Debug, thiserror::Error)]
pub enum ClientError {
    /// Could not connect.
    #[error(
        "cannot connect to the control socket {path}: {cause} (is `collector-hil run` running? see hil.control_socket)"
    )]
    Connect {
        /// The path.
        path: PathBuf,
        /// The OS error (not a `source`: printed once, here).
        cause: std::io::Error,
    },
    /// Reading or writing failed.
    #[error("control socket {path}: {cause}")]
    Io {
        /// The path.
        path: PathBuf,
        /// The OS error (not a `source`: printed once, here).
        cause: std::io::Error,
    },
    /// The plant sent something that is not a JSON reply.
    #[error("control socket {path}: bad reply `{reply}`")]
    Reply {
        /// The path.
        path: PathBuf,
        /// What came back.
        reply: String,
    },
}

/// Send one request and return the reply (the `ctl` client).
pub fn send(path: &Path, req: &Request, timeout: Duration) -> Result<Value, ClientError> {
    let io = |cause| ClientError::Io {
        path: path.to_path_buf(),
        cause,
    };
    let mut s = UnixStream::connect(path).map_err(|cause| ClientError::Connect {
        path: path.to_path_buf(),
        cause,
    })?;
    s.set_read_timeout(Some(timeout)).map_err(io)?;
    let line = serde_json::to_string(req).expect("requests serialise");
    writeln!(s, "{line}").map_err(io)?;
    let mut reply = String::new();
    BufReader::new(&s).read_line(&mut reply).map_err(io)?;
    serde_json::from_str(&reply).map_err(|_| ClientError::Reply {
        path: path.to_path_buf(),
        reply: reply.trim().to_string(),
    })
}

/// A reply for people: `key: value` lines, nested objects indented.
pub fn human(v: &Value) -> String {
    fn walk(out: &mut String, v: &Value, indent: usize) {
        if let Value::Object(m) = v {
            for (k, x) in m {
                if k == "ok" {
                    continue;
                }
                match x {
                    Value::Object(_) => {
                        out.push_str(&format!("{:indent$}{}:\n", "", k.replace('_', " ")));
                        walk(out, x, indent + 2);
                    }
                    Value::Array(a) => {
                        let items: Vec<String> = a.iter().map(plain).collect();
                        out.push_str(&format!(
                            "{:indent$}{}: {}\n",
                            "",
                            k.replace('_', " "),
                            if items.is_empty() {
                                "none".into()
                            } else {
                                items.join(", ")
                            }
                        ));
                    }
                    _ => out.push_str(&format!(
                        "{:indent$}{}: {}\n",
                        "",
                        k.replace('_', " "),
                        plain(x)
                    )),
                }
            }
        }
    }
    fn plain(v: &Value) -> String {
        match v {
            // A fault in a list: its id and text form.
            Value::Object(m) if m.contains_key("id") && m.contains_key("spec") => {
                format!("[{}] {}", plain(&m["id"]), plain(&m["spec"]))
            }
            Value::String(s) => s.clone(),
            Value::Null => "-".into(),
            Value::Number(n) => match n.as_f64() {
                Some(f) if n.is_f64() => format!("{f:.3}"),
                _ => n.to_string(),
            },
            other => other.to_string(),
        }
    }
    if v["ok"] == json!(false) {
        return format!("error: {}\n", plain(&v["error"]));
    }
    let mut out = String::new();
    walk(&mut out, v, 0);
    if out.is_empty() {
        out.push_str("ok\n");
    }
    out
}
