//! A fuzz harness (proptest) feeding random configs, profiles and quantity strings into
//! the loaders (random frames into the CAN decoders: `fuzz_frames.rs`) — no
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

use collector_hil::config::Config;
use collector_hil::model::SpeedProfile;
use collector_hil::units::{Kind, MAX_SPEED, parse_quantity};
use proptest::prelude::*;
use proptest::sample::select;
use proptest::test_runner::{Config as RunConfig, RngSeed, TestCaseError, TestError, TestRunner};

pub(super) const GOOD: &str = include_str!("../../hil-config/tacrv-1972.toml");

/// The seed of every target unless `PROPTEST_RNG_SEED` says otherwise.
pub(super) const SEED: u64 = 0xC0FF_EE00_1234_4321;

/// Run `test` on `cases` inputs of `strategy` (or `PROPTEST_CASES`); a failure panics with
/// the shrunk input. Returns the number of cases run.
pub(super) fn fuzz<S>(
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

pub(super) const NUMBERS: &[&str] = &[
    "0", "-0", "1", "-1", "1e300", "-1e300", "1e-300", "nan", "inf", "-inf", "1e30", "0.5",
    "1e308", "2e-308", "12.5", "abc", "", "NaN", "+inf", "1e", ".", "-", "0x10", "1_000",
];
pub(super) const UNITS: &[&str] = &[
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
pub(super) const ATOMS: &[&str] = &[
    "m", "mm", "in", "ft", "mi", "N", "lbf", "kg", "s", "ms", "us", "rad", "Hz", "kHz", "mph",
    "km", "h", "lb", "sec", "inch", "furlong", "",
];
pub(super) const KINDS: &[Kind] = &[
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
pub(super) fn number() -> impl Strategy<Value = String> {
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
pub(super) fn unit() -> impl Strategy<Value = String> {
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

pub(super) fn quantity() -> impl Strategy<Value = String> {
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
pub(super) fn keys() -> &'static [&'static str] {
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

pub(super) fn value() -> impl Strategy<Value = String> {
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
pub(super) fn check_config(
    text: &str,
    ok: &Cell<u64>,
    refused: &Cell<u64>,
) -> Result<(), TestCaseError> {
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

pub(super) fn cell() -> impl Strategy<Value = String> {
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
