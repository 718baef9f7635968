//! Issue 8 matrix, first row: a fuzz harness (proptest) feeding random frames into every
//! CAN decoder and random configs, profiles and quantity strings into the loaders — no
//! panic, no hang, every accepted value within range; decode(encode(x)) within one LSB.
//!
//! Each target is a proptest strategy run by a `TestRunner` with a fixed seed, so a CI
//! failure reproduces; a failing input is shrunk and printed as a minimal case (panics
//! inside a decoder are caught and shrunk the same way). Cases per target: the CI
//! default beside each target, or `PROPTEST_CASES` for all (by hand: longer runs,
//! `PROPTEST_RNG_SEED` for another seed). Each target prints its cases, what they fed
//! and the time taken (`--nocapture`). docs/reliability.md records the runs.

use std::cell::Cell;
use std::fmt::Debug;
use std::path::Path;
use std::sync::OnceLock;
use std::time::Instant;

use collector_hil::can::{
    self, BusStats, Frame, MESSAGES, Message, Signal, SignalType, sort_received,
};
use collector_hil::config::Config;
use collector_hil::controller::Observed;
use collector_hil::hil::rt::plant::Plant;
use collector_hil::model::SpeedProfile;
use collector_hil::units::{Kind, MAX_SPEED, MM_PER_M, parse_quantity};
use proptest::prelude::*;
use proptest::sample::select;
use proptest::test_runner::{Config as RunConfig, RngSeed, TestCaseError, TestError, TestRunner};

use super::preset;

const GOOD: &str = include_str!("../../hil-config/tacrv-1972.toml");

/// The seed of every target unless `PROPTEST_RNG_SEED` says otherwise.
const SEED: u64 = 0xC0FF_EE00_1234_4321;

/// Run `test` on `cases` inputs of `strategy` (or `PROPTEST_CASES`); a failure panics with
/// the shrunk input. Returns the number of cases run.
fn fuzz<S>(
    name: &str,
    cases: u32,
    strategy: S,
    test: impl Fn(S::Value) -> Result<(), TestCaseError>,
) -> u32
where
    S: Strategy,
    S::Value: Debug,
{
    // `default()` reads the PROPTEST_* variables.
    let mut config = RunConfig::default();
    if std::env::var_os("PROPTEST_CASES").is_none() {
        config.cases = cases;
    }
    if std::env::var_os("PROPTEST_RNG_SEED").is_none() {
        config.rng_seed = RngSeed::Fixed(SEED);
    }
    // The seed is fixed and the shrunk input is printed: no regression files beside the tests.
    config.failure_persistence = None;
    let cases = config.cases;
    let seed = config.rng_seed;
    let mut runner = TestRunner::new(config);
    let start = Instant::now();
    match runner.run(&strategy, test) {
        Ok(()) => {
            eprintln!(
                "fuzz {name}: {cases} cases in {:.2} s",
                start.elapsed().as_secs_f64()
            );
            cases
        }
        Err(TestError::Fail(why, input)) => {
            panic!("fuzz {name} failed ({seed:?}): {why}\nminimal failing input: {input:#?}")
        }
        Err(TestError::Abort(why)) => panic!("fuzz {name} aborted ({seed:?}): {why}"),
    }
}

// ---------------------------------------------------------------- quantity strings

const NUMBERS: &[&str] = &[
    "0", "-0", "1", "-1", "1e300", "-1e300", "1e-300", "nan", "inf", "-inf", "1e30", "0.5",
    "1e308", "2e-308", "12.5", "abc", "", "NaN", "+inf", "1e", ".", "-", "0x10", "1_000",
];
const UNITS: &[&str] = &[
    "m",
    "mm",
    "in",
    "ft",
    "mi",
    "N",
    "lbf",
    "kg",
    "lbf*s^2/in",
    "lbf/in",
    "N*s/m",
    "mph",
    "km/h",
    "m/s",
    "rad/s",
    "Hz",
    "kHz",
    "s",
    "ms",
    "us",
    "N/s",
    "s^127*s^127*s*rad",
    "m^-128",
    "s^12",
    "furlong",
    "",
    "^",
    "/",
    "**",
    "lb-sec^2/inch^2",
];
/// Unit names combined into products and quotients with powers.
const ATOMS: &[&str] = &[
    "m", "mm", "in", "ft", "mi", "N", "lbf", "kg", "s", "ms", "us", "rad", "Hz", "kHz", "mph",
    "km", "h", "lb", "sec", "inch", "furlong", "",
];
const KINDS: &[Kind] = &[
    Kind::Length,
    Kind::Force,
    Kind::Mass,
    Kind::MassPerLength,
    Kind::Stiffness,
    Kind::DampingCoefficient,
    Kind::Speed,
    Kind::AngularFrequency,
    Kind::Time,
    Kind::ForceRate,
    Kind::Rate,
];

/// Numbers as text: listed oddities, every float class (NaN and infinities included, as
/// bit patterns too), mantissas at every decimal exponent, and number-like strings.
fn number() -> impl Strategy<Value = String> {
    prop_oneof![
        select(NUMBERS).prop_map(str::to_string),
        any::<f64>().prop_map(|x| format!("{x:e}")),
        any::<u64>().prop_map(|b| format!("{}", f64::from_bits(b))),
        (-10.0..10.0f64, -330i32..330).prop_map(|(m, e)| format!("{m}e{e}")),
        "[-+]?[0-9]{0,4}(\\.[0-9]{0,3})?([eE][-+]?[0-9]{1,4})?",
    ]
}

/// Unit expressions: listed ones, products/quotients with powers (huge ones included, for
/// the checked exponent arithmetic), and unit-like strings.
fn unit() -> impl Strategy<Value = String> {
    let power = prop_oneof![Just(1i32), -3i32..4, -300i32..300];
    prop_oneof![
        3 => select(UNITS).prop_map(str::to_string),
        2 => prop::collection::vec((select(ATOMS), power, select(&["*", "/"][..])), 1..5)
            .prop_map(|parts| {
                let mut u = String::new();
                for (i, (atom, p, op)) in parts.iter().enumerate() {
                    if i > 0 {
                        u.push_str(op);
                    }
                    u.push_str(atom);
                    if *p != 1 {
                        u.push_str(&format!("^{p}"));
                    }
                }
                u
            }),
        1 => "[a-zA-Z^*/0-9 .()-]{0,12}",
    ]
}

fn quantity() -> impl Strategy<Value = String> {
    prop_oneof![
        8 => (number(), select(&["", " ", "  ", "\t"][..]), unit())
            .prop_map(|(n, sep, u)| format!("{n}{sep}{u}")),
        1 => any::<String>(),
    ]
}

#[test]
fn random_quantities_never_panic_and_stay_in_range() {
    fuzz(
        "quantities",
        20_000,
        (quantity(), select(KINDS)),
        |(text, kind)| {
            if let Ok(v) = parse_quantity(&text, kind) {
                prop_assert!(
                    v.is_finite() && v.abs() <= kind.max_magnitude(),
                    "{text:?} as {kind:?} gave {v}"
                );
            }
            Ok(())
        },
    );
}

// ---------------------------------------------------------------- configs

/// The keys of the good preset (`key = value` lines).
fn keys() -> &'static [&'static str] {
    static KEYS: OnceLock<Vec<&'static str>> = OnceLock::new();
    KEYS.get_or_init(|| {
        let keys: Vec<&str> = GOOD
            .lines()
            .filter_map(|l| l.split_once(" = ").map(|(k, _)| k.trim()))
            .filter(|k| !k.starts_with('#') && !k.is_empty())
            .collect();
        assert!(keys.len() > 10);
        keys
    })
}

fn value() -> impl Strategy<Value = String> {
    prop_oneof![
        1 => select(NUMBERS).prop_map(str::to_string),
        1 => Just("true".to_string()),
        1 => Just("[\"1 m\", \"1e300 m\"]".to_string()),
        1 => Just("\"static\"".to_string()),
        3 => quantity().prop_map(|q| format!("{q:?}")),
        1 => number(),
    ]
}

/// What `Config::parse` of any text must satisfy: accepted ⇒ finite and within range;
/// refused ⇒ the message starts with the file name.
fn check_config(text: &str, ok: &Cell<u64>, refused: &Cell<u64>) -> Result<(), TestCaseError> {
    match Config::parse(text, Path::new("fuzz.toml")) {
        Ok(cfg) => {
            ok.set(ok.get() + 1);
            prop_assert!(cfg.model.span.is_finite() && cfg.model.span > 0.0);
            prop_assert!(cfg.model.collector_mass.is_finite() && cfg.model.collector_mass > 0.0);
            prop_assert!(cfg.integration.dt > 0.0 && cfg.integration.dt.is_finite());
            prop_assert!(cfg.hil.plant.rate_hz > 0.0 && cfg.hil.plant.rate_hz <= 10_000.0);
        }
        Err(e) => {
            refused.set(refused.get() + 1);
            prop_assert!(e.to_string().starts_with("fuzz.toml"), "{e}");
        }
    }
    Ok(())
}

#[test]
fn random_configs_never_panic() {
    let (ok, refused) = (Cell::new(0u64), Cell::new(0u64));
    // One to three values of the good preset replaced.
    let edits = prop::collection::vec((0..keys().len(), value()), 1..=3);
    fuzz("configs (values replaced)", 2_000, edits, |edits| {
        let mut text = GOOD.to_string();
        for (k, v) in &edits {
            let key = keys()[*k];
            let start = text.find(&format!("{key} = ")).unwrap();
            let end = text[start..].find('\n').map_or(text.len(), |e| start + e);
            text.replace_range(start..end, &format!("{key} = {v}"));
        }
        check_config(&text, &ok, &refused)
    });
    eprintln!(
        "configs (values replaced): {} accepted, {} refused",
        ok.get(),
        refused.get()
    );
    assert!(
        ok.get() > 0 && refused.get() > 0,
        "ok {ok:?}, refused {refused:?}"
    );

    // Characters of the good preset inserted, deleted or replaced (TOML syntax broken).
    let (ok, refused) = (Cell::new(0u64), Cell::new(0u64));
    let chars = prop_oneof![
        select(
            &[
                '"', '=', '[', ']', '\n', '#', '.', ',', ' ', '\0', 'é', '{', '}', '\\'
            ][..]
        ),
        any::<char>(),
        prop::char::range('0', '9'),
    ];
    let mutations = prop::collection::vec((any::<prop::sample::Index>(), 0..3u8, chars), 1..8);
    fuzz(
        "configs (characters mutated)",
        2_000,
        mutations,
        |mutations| {
            let mut text: Vec<char> = GOOD.chars().collect();
            for (at, op, c) in &mutations {
                let i = at.index(text.len());
                match op {
                    0 => text.insert(i, *c),
                    1 => {
                        text.remove(i);
                    }
                    _ => text[i] = *c,
                }
            }
            check_config(&text.iter().collect::<String>(), &ok, &refused)
        },
    );
    eprintln!(
        "configs (characters mutated): {} accepted, {} refused",
        ok.get(),
        refused.get()
    );
    assert!(refused.get() > 0, "ok {ok:?}, refused {refused:?}");
}

// ---------------------------------------------------------------- speed profiles

fn cell() -> impl Strategy<Value = String> {
    prop_oneof![
        select(NUMBERS).prop_map(str::to_string),
        any::<f64>().prop_map(|x| format!("{x:e}")),
        number(),
    ]
}

#[test]
fn random_profiles_never_panic() {
    let heads = prop_oneof![
        4 => select(
            &[
                "time_s,speed_mph",
                "time (ms), speed (km/h)",
                "t,v",
                "time_s,speed (mi/s)",
                "time_s,speed_m_per_s",
                "",
            ][..]
        )
        .prop_map(str::to_string),
        1 => "[a-z_ (),/\\[\\]]{0,24}",
    ];
    let rows = prop::collection::vec((cell(), select(&[",", ", ", ";", ",,"][..]), cell()), 0..8);
    fuzz("profiles", 2_000, (heads, rows), |(head, rows)| {
        let mut text = format!("{head}\n");
        for (t, sep, v) in &rows {
            text.push_str(&format!("{t}{sep}{v}\n"));
        }
        if let Ok(p) = SpeedProfile::parse(&text) {
            for &(t, v) in p.points() {
                prop_assert!(t.is_finite(), "{text:?}: time {t}");
                prop_assert!((0.0..=MAX_SPEED).contains(&v), "{text:?}: speed {v}");
            }
            let m = p.mean_speed(0.0, 1e-3);
            prop_assert!(m.is_finite(), "{text:?}: mean {m}");
        }
        Ok(())
    });
}

/// The measured rail-irregularity reader (`position_m,height_mm` CSV) has the same
/// header parsing: the same inputs into it.
#[test]
fn random_measured_irregularity_profiles_never_panic() {
    let heads = prop_oneof![
        3 => select(&["position_m,height_mm", "x (m), h (mm)", "x_m,h_in", "position,height", ""][..])
            .prop_map(str::to_string),
        1 => "[a-z_ (),/\\[\\]]{0,24}",
    ];
    let rows = prop::collection::vec((cell(), select(&[",", ", ", ";"][..]), cell()), 0..8);
    fuzz(
        "irregularity profiles",
        2_000,
        (heads, rows),
        |(head, rows)| {
            let mut text = format!("{head}\n");
            for (x, sep, h) in &rows {
                text.push_str(&format!("{x}{sep}{h}\n"));
            }
            use collector_hil::model::rail::irregularity::{Track, parse_measured};
            if let Ok(Track::Points(p)) = parse_measured(&text) {
                for w in p.windows(2) {
                    prop_assert!(w[0].0.is_finite() && w[0].0 < w[1].0, "{text:?}: {p:?}");
                }
                for &(_, h) in &p {
                    prop_assert!(h.is_finite() && h.abs() <= 0.1, "{text:?}: height {h}");
                }
            }
            Ok(())
        },
    );
}

// ---------------------------------------------------------------- CAN: the codec

/// Every signal of every message, with its message.
fn signals() -> Vec<(&'static Message, usize)> {
    MESSAGES
        .iter()
        .flat_map(|m| (0..m.signals.len()).map(move |i| (m, i)))
        .collect()
}

/// The physical range a signal's raw field can express.
fn raw_range(s: &Signal) -> (f64, f64) {
    let (lo, hi) = match s.kind {
        SignalType::Unsigned => (0.0, ((1u128 << s.len) - 1) as f64),
        SignalType::Signed => (
            -((1u128 << (s.len - 1)) as f64),
            ((1u128 << (s.len - 1)) - 1) as f64,
        ),
        SignalType::Float32 => return (f64::NEG_INFINITY, f64::INFINITY),
    };
    let (a, b) = (lo * s.factor + s.offset, hi * s.factor + s.offset);
    (a.min(b), a.max(b))
}

/// Any payload into every signal decoder: the value lies in the raw field's range, and a
/// value within the signal's range encodes back to the same bits' value.
#[test]
fn any_payload_decodes_within_each_signals_field() {
    let all = signals();
    fuzz(
        "signal decoders",
        10_000,
        (select(all), any::<[u8; 8]>()),
        |((m, i), data)| {
            let s = &m.signals[i];
            let v = can::decode(s, &data);
            if s.kind == SignalType::Float32 {
                return Ok(());
            }
            let (lo, hi) = raw_range(s);
            prop_assert!(
                v.is_finite() && v >= lo - s.factor * 1e-9 && v <= hi + s.factor * 1e-9,
                "{}.{} decoded {v} from {data:02X?}, field range {lo}..{hi}",
                m.name,
                s.name
            );
            if (s.min..=s.max).contains(&v) {
                let mut d = [0u8; 8];
                prop_assert!(
                    !can::encode(s, v, &mut d),
                    "{}.{} = {v} saturated",
                    m.name,
                    s.name
                );
                prop_assert_eq!(can::decode(s, &d), v, "{}.{}", m.name, s.name);
            }
            Ok(())
        },
    );
}

/// decode(encode(x)) within one LSB for every signal of every message, all signals of a
/// message encoded into one frame (so an overlap of fields would show).
#[test]
fn decode_of_encode_is_within_one_lsb_for_every_signal_of_every_message() {
    let messages = (0..MESSAGES.len()).prop_flat_map(|m| {
        let ranges: Vec<_> = MESSAGES[m]
            .signals
            .iter()
            .map(|s| prop_oneof![Just(s.min), Just(s.max), s.min..=s.max])
            .collect();
        (Just(m), ranges)
    });
    let n = fuzz("decode(encode(x))", 10_000, messages, |(m, values)| {
        let m = &MESSAGES[m];
        let (frame, saturated) = can::encode_message(m, m.default_id, &values);
        prop_assert!(!saturated, "{}: {values:?} saturated", m.name);
        for (s, &x) in m.signals.iter().zip(&values) {
            let y = can::decode(s, &frame.data);
            prop_assert!(
                (y - x).abs() <= s.factor * (1.0 + 1e-9),
                "{}.{}: {x} came back as {y}",
                m.name,
                s.name
            );
        }
        Ok(())
    });
    eprintln!("decode(encode(x)): {n} messages, every signal of each");
}

/// Any frame into the controller's decoder of the plant's frames (`Observed`).
#[test]
fn any_frame_into_the_controllers_decoder_gives_values_in_range() {
    let cfg = preset("tacrv-1972.toml", &[]);
    let ids = cfg.hil.plant.ids;
    let id = prop_oneof![
        3 => select(vec![ids.plant_forces, ids.plant_motion, ids.plant_status, ids.plant_rails]),
        1 => any::<u16>(),
    ];
    let frames = prop::collection::vec((id, 0u8..=8, any::<[u8; 8]>()), 1..16);
    let motion = |s: &Signal| {
        let (lo, hi) = raw_range(s);
        (lo / MM_PER_M, hi / MM_PER_M)
    };
    let (disp, vel) = (
        motion(can::signal::COLLECTOR_DISP),
        motion(can::signal::COLLECTOR_VEL),
    );
    fuzz("controller decoder", 10_000, frames, |frames| {
        let mut o = Observed::default();
        for &(id, len, data) in &frames {
            o.update(&ids, &Frame { id, len, data });
            prop_assert!((disp.0..=disp.1).contains(&o.collector_disp), "{o:?}");
            prop_assert!((vel.0..=vel.1).contains(&o.collector_vel), "{o:?}");
        }
        Ok(())
    });
}

// ---------------------------------------------------------------- CAN: into the plant

const EFF: u32 = libc::CAN_EFF_FLAG;
const RTR: u32 = libc::CAN_RTR_FLAG;
const ERR: u32 = libc::CAN_ERR_FLAG;
/// The payload lengths a CAN FD frame can have (the kernel refuses others).
const FD_LENS: &[usize] = &[0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64];

/// One step of a fuzzed bus history.
#[derive(Clone, Debug)]
enum Op {
    /// A frame as the kernel hands it to the socket: id word with EFF/RTR/ERR flags,
    /// classical (≤ 8 bytes) or FD (an FD length), sorted by `sort_received` as
    /// `SocketCanBus::try_recv` sorts it, then into `Plant::on_frame` if it is data.
    Raw {
        id_word: u32,
        fd: bool,
        data: Vec<u8>,
    },
    /// A well-formed `DamperCommand` (length 8) with any mode, counter step and values.
    Command {
        mode: u8,
        counter_step: u8,
        force: f64,
        coefficient: f64,
    },
    /// A `SpeedCommand` with any speed (km/h field) and length.
    Speed { kmh: f64, len: u8 },
    /// Plant ticks.
    Tick(u8),
}

fn force() -> impl Strategy<Value = f64> {
    prop_oneof![
        -2.5e4..2.5e4f64,
        any::<f64>(),
        select(
            &[
                f64::NAN,
                f64::INFINITY,
                -f64::INFINITY,
                1e4,
                -1e4,
                1e4 + 1.0,
                0.0
            ][..]
        ),
    ]
}

fn op(command: u16, speed: u16) -> impl Strategy<Value = Op> {
    let base = prop_oneof![
        3 => select(vec![command, speed, 0x7FF, 0, 0x101]).prop_map(u32::from),
        1 => any::<u32>().prop_map(|i| i & libc::CAN_EFF_MASK),
    ];
    let flags = prop_oneof![
        4 => Just(0),
        1 => select(&[EFF, RTR, ERR, EFF | RTR, EFF | ERR, RTR | ERR][..]),
        1 => any::<u32>().prop_map(|f| f & (EFF | RTR | ERR)),
    ];
    let payload = any::<bool>().prop_flat_map(|fd| {
        let len = if fd {
            select(FD_LENS).boxed()
        } else {
            (0usize..=8).boxed()
        };
        (
            Just(fd),
            len.prop_flat_map(|n| prop::collection::vec(any::<u8>(), n)),
        )
    });
    let raw = (base, flags, payload).prop_map(|(base, flags, (fd, data))| Op::Raw {
        id_word: base | flags,
        fd,
        data,
    });
    let step = prop_oneof![4 => Just(1u8), 1 => any::<u8>()];
    let command_op =
        (0u8..=3, step, force(), force()).prop_map(|(mode, counter_step, force, coefficient)| {
            Op::Command {
                mode,
                counter_step,
                force,
                coefficient,
            }
        });
    let speed_op = (
        prop_oneof![0.0..700.0f64, any::<f64>()],
        prop_oneof![4 => Just(8u8), 1 => 0u8..=8],
    )
        .prop_map(|(kmh, len)| Op::Speed { kmh, len });
    prop_oneof![
        4 => raw,
        4 => command_op,
        1 => speed_op,
        2 => (1u8..20).prop_map(Op::Tick),
    ]
}

/// The kernel's `struct can_frame` / `struct canfd_frame` for an `Op::Raw`.
fn kernel_frame(id_word: u32, fd: bool, data: &[u8]) -> socketcan::CanAnyFrame {
    let len = data.len();
    if fd {
        // SAFETY: canfd_frame is plain integers; all-zero is a valid value.
        let mut f: libc::canfd_frame = unsafe { std::mem::zeroed() };
        f.can_id = id_word;
        f.len = len as u8;
        f.data[..len].copy_from_slice(data);
        socketcan::CanAnyFrame::from(f)
    } else {
        // SAFETY: can_frame is plain integers; all-zero is a valid value.
        let mut f: libc::can_frame = unsafe { std::mem::zeroed() };
        f.can_id = id_word;
        f.can_dlc = len as u8;
        f.data[..len].copy_from_slice(data);
        socketcan::CanAnyFrame::from(f)
    }
}

/// Random bus histories into the plant: every frame lands in exactly one counted category,
/// nothing panics, and after every tick what the plant applies and sends is finite and
/// within its bounds.
#[test]
fn random_frames_never_panic_the_plant_and_each_lands_in_one_category() {
    let cfg = preset("tacrv-1972.toml", &["hil.speed_source=\"bus\""]);
    let h = &cfg.hil;
    let ids = h.plant.ids;
    let a = h.plant.actuator;
    let fed = Cell::new(0u64);
    let histories = prop::collection::vec(op(ids.damper_command, ids.speed_command), 1..64);
    fuzz("plant frames", 10_000, histories, |ops| {
        let mut plant = Plant::new(cfg.model.clone(), h.integration, h.plant.clone());
        let mut stats = BusStats::default();
        let (mut frames, mut counter) = (0u64, 0u8);
        for op in &ops {
            match *op {
                Op::Raw {
                    id_word,
                    fd,
                    ref data,
                } => {
                    frames += 1;
                    let len = data.len();
                    if let Some(f) = stats.count(sort_received(&kernel_frame(id_word, fd, data))) {
                        let remote_or_error = !fd && id_word & (RTR | ERR) != 0;
                        prop_assert!(id_word & EFF == 0 && !remote_or_error, "{f:?} handed on");
                        prop_assert_eq!(f.len as usize, len, "true length kept");
                        prop_assert_eq!(f.payload(), &data[..len.min(8)]);
                        plant.on_frame(&f);
                    }
                }
                Op::Command {
                    mode,
                    counter_step,
                    force,
                    coefficient,
                } => {
                    frames += 1;
                    counter = counter.wrapping_add(counter_step);
                    let f =
                        can::damper_command(ids.damper_command, mode, counter, force, coefficient);
                    plant.on_frame(&f);
                }
                Op::Speed { kmh, len } => {
                    frames += 1;
                    let mut f = can::speed_command(ids.speed_command, kmh / 3.6, counter);
                    f.len = len;
                    plant.on_frame(&f);
                }
                Op::Tick(n) => {
                    for _ in 0..n {
                        let sent = plant.tick();
                        let mut seen = Observed::default();
                        for f in sent.iter() {
                            seen.update(&ids, f);
                        }
                        prop_assert!(
                            seen.collector_disp.is_finite() && seen.collector_vel.is_finite()
                        );
                    }
                    let applied = plant.applied();
                    prop_assert!(applied.damper_force.abs() <= a.max_force, "{applied:?}");
                    if let Some(c) = applied.brush_damping {
                        prop_assert!((0.0..=a.max_coefficient).contains(&c), "{applied:?}");
                    }
                    prop_assert!((0.0..=MAX_SPEED).contains(&applied.speed), "{applied:?}");
                    prop_assert!(plant.commanded_force().abs() <= a.command_force_limit);
                    let o = plant.outputs();
                    prop_assert!(
                        o.position.is_finite() && o.collector_disp.is_finite(),
                        "{o:?}"
                    );
                }
            }
            // Every frame so far in exactly one category.
            let c = plant.counters();
            prop_assert!(c.rejected_commands() <= c.commands_received);
            let counted = c.commands_received
                + c.speed_commands
                + c.speed_rejected
                + c.unknown_frames
                + stats.extended
                + stats.remote
                + stats.error_frames;
            prop_assert_eq!(counted, frames, "{:?} {:?}", c, stats);
        }
        fed.set(fed.get() + frames);
        Ok(())
    });
    eprintln!("plant frames: {} frames fed in all", fed.get());
}
