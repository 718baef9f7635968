//! Issue 8 matrix: SIGSTOP of the loop under systemd → the watchdog pings stop → systemd
//! restarts the unit. A real systemd manager, not a stand-in: the test starts a user
//! manager (`systemd --user`) of its own and runs `collector-hil run --interface inprocess`
//! in it with `systemd-run --user`, the watchdog and restart settings taken from the shipped
//! unit (`systemd/collector-hil.service`: `Type`, `NotifyAccess`, `WatchdogSec`, `Restart`,
//! `RestartSec`; its sandboxing needs the system manager and is checked by
//! `systemd-analyze` in `.ci/run`).
//!
//! A user manager refuses to start unless the machine was booted with systemd
//! (`/run/systemd/system` exists), and PID 1 here is not systemd; so the manager runs in a
//! private mount namespace (`unshare -m`) with a tmpfs over `/run` holding that directory.
//! Nothing outside the namespace changes; the manager's sockets are in a temporary
//! `XDG_RUNTIME_DIR`, where `systemctl --user` and `systemd-run --user` find them.
//!
//! Where no user manager can start (not root, no `systemd`, no mount namespaces) the test
//! says why and passes without checking anything, unless `COLLECTOR_HIL_REQUIRE_SYSTEMD=1`
//! (set by `.ci/run`), which turns that into a failure.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// A `systemd --user` of the test's own, stopped (SIGTERM, then SIGKILL) when dropped.
struct Manager {
    child: Child,
    runtime: tempfile::TempDir,
    log: PathBuf,
}

impl Manager {
    fn start() -> Result<Manager, String> {
        // SAFETY: getuid(2) has no preconditions.
        if unsafe { libc::getuid() } != 0 {
            return Err("not root: mounting in a private namespace needs root".into());
        }
        for tool in ["systemd", "systemd-run", "systemctl", "unshare"] {
            let found = Command::new("sh")
                .args(["-c", &format!("command -v {tool}")])
                .stdout(Stdio::null())
                .status()
                .is_ok_and(|s| s.success());
            if !found {
                return Err(format!("`{tool}` is not installed"));
            }
        }
        let runtime = tempfile::tempdir().map_err(|e| e.to_string())?;
        let log = runtime.path().join("manager.log");
        let out = std::fs::File::create(&log).map_err(|e| e.to_string())?;
        let child = Command::new("unshare")
            .args(["-m", "--propagation", "private", "sh", "-c"])
            .arg(
                "mount -t tmpfs tmpfs /run && mkdir -p /run/systemd/system && \
                 exec systemd --user --log-target=console",
            )
            .env("XDG_RUNTIME_DIR", runtime.path())
            .stdin(Stdio::null())
            .stdout(out.try_clone().map_err(|e| e.to_string())?)
            .stderr(out)
            .spawn()
            .map_err(|e| format!("unshare: {e}"))?;
        let mut m = Manager {
            child,
            runtime,
            log,
        };
        // Up when it answers on its private socket (bounded: a hang guard, not a measure).
        let start = Instant::now();
        loop {
            if let Some(status) = m.child.try_wait().map_err(|e| e.to_string())? {
                return Err(format!(
                    "the user manager exited ({status}): {}",
                    std::fs::read_to_string(&m.log).unwrap_or_default()
                ));
            }
            if m.systemctl(&["show", "--property=Version"]).is_ok() {
                return Ok(m);
            }
            if start.elapsed() > Duration::from_secs(60) {
                return Err("the user manager did not answer within 60 s".into());
            }
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    fn user_command(&self, program: &str) -> Command {
        let mut c = Command::new(program);
        c.arg("--user")
            .env("XDG_RUNTIME_DIR", self.runtime.path())
            .env_remove("DBUS_SESSION_BUS_ADDRESS")
            .stdin(Stdio::null());
        c
    }

    fn systemctl(&self, args: &[&str]) -> Result<String, String> {
        let out = self
            .user_command("systemctl")
            .args(args)
            .output()
            .map_err(|e| e.to_string())?;
        if out.status.success() {
            Ok(String::from_utf8_lossy(&out.stdout).into_owned())
        } else {
            Err(String::from_utf8_lossy(&out.stderr).into_owned())
        }
    }

    /// One property of a unit (`systemctl --user show -p NAME --value`).
    fn prop(&self, unit: &str, name: &str) -> String {
        self.systemctl(&["show", unit, "-p", name, "--value"])
            .unwrap_or_else(|e| panic!("systemctl show {unit} {name}: {e}"))
            .trim()
            .to_string()
    }
}

impl Drop for Manager {
    fn drop(&mut self) {
        let pid = self.child.id() as libc::pid_t;
        // SAFETY: kill(2) on our own child (unshare execs sh, which execs systemd).
        unsafe { libc::kill(pid, libc::SIGTERM) };
        let start = Instant::now();
        while start.elapsed() < Duration::from_secs(20) {
            if let Ok(Some(_)) = self.child.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// The `[Service]` settings of the shipped unit that decide start, watchdog and restart.
fn shipped_unit_settings() -> Vec<(String, String)> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("systemd/collector-hil.service");
    let text = std::fs::read_to_string(&path).unwrap();
    let keys = [
        "Type",
        "NotifyAccess",
        "WatchdogSec",
        "Restart",
        "RestartSec",
    ];
    let settings: Vec<(String, String)> = text
        .lines()
        .filter_map(|l| l.split_once('='))
        .filter(|(k, _)| keys.contains(&k.trim()))
        .map(|(k, v)| (k.trim().to_string(), v.trim().to_string()))
        .collect();
    for k in keys {
        assert!(
            settings.iter().any(|(key, _)| key == k),
            "{} has no {k}=",
            path.display()
        );
    }
    settings
}

fn seconds(setting: &str) -> f64 {
    let s = setting.trim();
    s.strip_suffix("ms")
        .map(|ms| ms.parse::<f64>().unwrap() / 1000.0)
        .or_else(|| s.strip_suffix('s').map(|x| x.parse().unwrap()))
        .unwrap_or_else(|| s.parse().unwrap())
}

fn alive(pid: u32) -> bool {
    // A reaped process has no /proc entry; a zombie says so in its status.
    std::fs::read_to_string(format!("/proc/{pid}/status")).is_ok_and(|s| {
        !s.lines()
            .any(|l| l.starts_with("State:") && l.contains('Z'))
    })
}

#[test]
fn sigstop_of_the_loop_under_a_systemd_manager_stops_the_pings_and_systemd_restarts_it() {
    let manager = match Manager::start() {
        Ok(m) => m,
        Err(why) => {
            assert!(
                std::env::var_os("COLLECTOR_HIL_REQUIRE_SYSTEMD").is_none(),
                "COLLECTOR_HIL_REQUIRE_SYSTEMD is set and no user manager could start: {why}"
            );
            eprintln!("SKIPPED: no systemd user manager could start here: {why}");
            return;
        }
    };
    let settings = shipped_unit_settings();
    let watchdog = seconds(&settings.iter().find(|(k, _)| k == "WatchdogSec").unwrap().1);
    let unit = format!("collector-hil-watchdog-{}.service", std::process::id());
    let sock = format!(
        "hil.control_socket=\"{}\"",
        manager.runtime.path().join("c.sock").display()
    );
    let mut run = manager.user_command("systemd-run");
    run.args(["--unit", &unit, "--quiet"]);
    for (k, v) in &settings {
        run.args(["-p", &format!("{k}={v}")]);
    }
    // The watchdog's signal is SIGABRT: no core file of the test binary's daemon.
    run.args(["-p", "LimitCORE=0"])
        .arg(format!(
            "--working-directory={}",
            env!("CARGO_MANIFEST_DIR")
        ))
        .arg(env!("CARGO_BIN_EXE_collector-hil"))
        .args(["run", "--interface", "inprocess", "--set", &sock]);
    // Type=notify: systemd-run returns once the daemon has said READY=1.
    let out = run.output().unwrap();
    assert!(
        out.status.success(),
        "systemd-run: {}\nmanager: {}",
        String::from_utf8_lossy(&out.stderr),
        std::fs::read_to_string(&manager.log).unwrap_or_default()
    );
    let prop = |name: &str| manager.prop(&unit, name);
    assert_eq!(prop("SubState"), "running");
    assert_eq!(
        prop("WatchdogUSec"),
        format!("{}s", watchdog),
        "WatchdogSec"
    );
    let first: u32 = prop("MainPID").parse().unwrap();
    assert!(first > 0 && alive(first));

    // While the loop runs, its pings keep the watchdog quiet over two intervals.
    std::thread::sleep(Duration::from_secs_f64(2.0 * watchdog));
    assert_eq!(
        prop("NRestarts"),
        "0",
        "restarted while the loop was running"
    );
    assert_eq!(prop("MainPID"), first.to_string());

    // SIGSTOP: no more pings; systemd's watchdog fires (Result=watchdog while the unit
    // waits RestartSec), kills the stopped process and starts a new one.
    // SAFETY: kill(2) on the daemon this test started.
    assert_eq!(
        unsafe { libc::kill(first as libc::pid_t, libc::SIGSTOP) },
        0
    );
    let (mut saw_watchdog, mut states) = (false, Vec::new());
    let start = Instant::now();
    let second: u32 = loop {
        let show = manager
            .systemctl(&[
                "show",
                &unit,
                "-p",
                "Result",
                "-p",
                "NRestarts",
                "-p",
                "MainPID",
                "-p",
                "SubState",
            ])
            .unwrap();
        let get = |k: &str| {
            show.lines()
                .find_map(|l| l.strip_prefix(&format!("{k}=")))
                .unwrap_or("")
                .to_string()
        };
        saw_watchdog |= get("Result") == "watchdog";
        let state = format!("{} {}", get("SubState"), get("Result"));
        if states.last() != Some(&state) {
            states.push(state);
        }
        let pid: u32 = get("MainPID").parse().unwrap_or(0);
        if get("NRestarts") == "1" && get("SubState") == "running" && pid != 0 {
            break pid;
        }
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "no restart within 120 s of SIGSTOP; states {states:?}"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    eprintln!("after SIGSTOP of {first}: {states:?}; new main PID {second}");
    assert!(
        saw_watchdog,
        "the unit never showed Result=watchdog: {states:?}"
    );
    assert_ne!(second, first);
    assert!(!alive(first), "the stopped daemon {first} is still there");

    // The restarted daemon pings from its own loop: no second restart over two intervals.
    std::thread::sleep(Duration::from_secs_f64(2.0 * watchdog));
    assert_eq!(
        prop("NRestarts"),
        "1",
        "the restarted daemon was restarted again"
    );
    assert_eq!(prop("MainPID"), second.to_string());

    // `systemctl stop` sends SIGTERM: a clean exit, so the unit's result is success.
    manager.systemctl(&["stop", &unit]).unwrap();
    assert_eq!(prop("Result"), "success");
    assert_eq!(prop("ExecMainStatus"), "0");
    assert!(!alive(second));
}
