//! Fuzzing the CAN side: any payload decodes within each signal's field, encode/decode within
//! one LSB, any frame into the controller's decoder or the plant lands in one category without
//! a panic.

use super::preset;
use collector_hil::can::{
    self, BusStats, Frame, MESSAGES, Message, Signal, SignalType, sort_received,
};
use collector_hil::controller::Observed;
use collector_hil::hil::rt::plant::Plant;
use collector_hil::units::{MAX_SPEED, MM_PER_M};
use proptest::prelude::*;
use proptest::sample::select;
use std::cell::Cell;
use std::fmt::Debug;

use super::fuzz_inputs::*;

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
