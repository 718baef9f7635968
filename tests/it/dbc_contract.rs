//! The committed DBC is the contract: current, parseable, and equal to the codec signal by signal.

use can_dbc::{
    AttributeValue, ByteOrder, Dbc, MessageId, NumericValue, SignalExtendedValueType, ValueType,
};
use collector_hil::can::{MESSAGES, SignalType};

const DBC: &str = include_str!("../../hil-config/collector-hil.dbc");

fn num(v: &NumericValue) -> f64 {
    match v {
        NumericValue::Uint(u) => *u as f64,
        NumericValue::Int(i) => *i as f64,
        NumericValue::Double(d) => *d,
    }
}

#[test]
fn committed_dbc_is_what_the_codec_writes() {
    assert_eq!(
        DBC,
        collector_hil::can::dbc::dbc_text(&Default::default()),
        "regenerate with `collector-hil dbc > hil-config/collector-hil.dbc`"
    );
}

#[test]
fn every_signal_in_the_dbc_matches_the_codec() {
    let dbc = Dbc::try_from(DBC).expect("the DBC parses");
    assert_eq!(dbc.messages.len(), MESSAGES.len());
    for m in MESSAGES {
        let id = MessageId::Standard(m.default_id);
        let dm = dbc
            .messages
            .iter()
            .find(|x| x.id == id)
            .unwrap_or_else(|| panic!("{} missing", m.name));
        assert_eq!(dm.name, m.name);
        assert_eq!(dm.size, 8);
        assert_eq!(dm.signals.len(), m.signals.len(), "{}", m.name);
        match dbc.message_attribute(id, "GenMsgCycleTime") {
            Some(AttributeValue::Uint(ms)) => {
                assert_eq!(*ms, m.every_ticks as u64, "{} cycle time", m.name)
            }
            Some(AttributeValue::Int(ms)) => {
                assert_eq!(*ms, m.every_ticks as i64, "{} cycle time", m.name)
            }
            other => panic!("{}: GenMsgCycleTime {other:?}", m.name),
        }
        for s in m.signals {
            let ds = dm
                .signals
                .iter()
                .find(|x| x.name == s.name)
                .unwrap_or_else(|| panic!("{}.{} missing", m.name, s.name));
            let what = format!("{}.{}", m.name, s.name);
            assert_eq!(ds.start_bit, s.start as u64, "{what} start");
            assert_eq!(ds.size, s.len as u64, "{what} size");
            assert_eq!(ds.byte_order, ByteOrder::LittleEndian, "{what}");
            let signed = ds.value_type == ValueType::Signed;
            assert_eq!(signed, s.kind == SignalType::Signed, "{what} sign");
            let float = matches!(
                dbc.extended_value_type_for_signal(id, s.name),
                Some(SignalExtendedValueType::IEEEfloat32Bit)
            );
            assert_eq!(float, s.kind == SignalType::Float32, "{what} float");
            assert!(
                (ds.factor - s.factor).abs() <= 1e-15 * s.factor.abs(),
                "{what} factor {} vs {}",
                ds.factor,
                s.factor
            );
            assert_eq!(ds.offset, s.offset, "{what} offset");
            assert!(
                (num(&ds.min) - s.min).abs() < 1e-9 && (num(&ds.max) - s.max).abs() < 1e-9,
                "{what} range"
            );
            assert_eq!(ds.unit, s.unit, "{what} unit");
        }
    }
    assert!(
        dbc.value_descriptions_for_signal(MessageId::Standard(0x200), "Mode")
            .is_some()
    );
}

#[test]
fn dbc_for_a_config_carries_its_ids_rate_and_status_interval() {
    let cfg = super::preset(
        "closed-loop-demo.toml",
        &[
            "hil.rate=\"500 Hz\"",
            "hil.status_every_ticks=25",
            "hil.ids.damper_command=0x321",
            "hil.ids.plant_status=0x1F0",
        ],
    );
    let plant = &cfg.hil.plant;
    let text = collector_hil::can::dbc::dbc_text(&plant.layout());
    let dbc = Dbc::try_from(text.as_str()).expect("the DBC parses");
    let cycle = |id: u16| match dbc.message_attribute(MessageId::Standard(id), "GenMsgCycleTime") {
        Some(AttributeValue::Uint(ms)) => *ms as i64,
        Some(AttributeValue::Int(ms)) => *ms,
        other => panic!("{id:#x}: GenMsgCycleTime {other:?}"),
    };
    let by_id = |id: u16| {
        dbc.messages
            .iter()
            .find(|m| m.id == MessageId::Standard(id))
            .map(|m| m.name.as_str())
    };
    assert_eq!(by_id(0x321), Some("DamperCommand"));
    assert_eq!(by_id(0x1F0), Some("PlantStatus"));
    assert_eq!(by_id(0x200), None, "the default DamperCommand id is gone");
    assert_eq!(cycle(0x1F0), 50, "25 ticks at 500 Hz");
    assert_eq!(cycle(plant.ids.plant_forces), 2, "every tick at 500 Hz");
    assert_eq!(cycle(0x321), 2, "a command every tick at 500 Hz");
    assert!(
        dbc.value_descriptions_for_signal(MessageId::Standard(0x321), "Mode")
            .is_some()
    );
    assert!(
        dbc.value_descriptions_for_signal(MessageId::Standard(0x1F0), "State")
            .is_some()
    );
}

#[test]
fn the_plants_frames_decode_to_its_outputs() {
    // The codec seen from the bus: what a controller decodes is what the plant computed,
    // to half a step of each signal (a scale or offset bug in encode or decode shows).
    use collector_hil::can::{decode, signal};
    let cfg = super::preset("tacrv-1972.toml", &[]);
    let h = &cfg.hil;
    let ids = h.plant.ids;
    let mut plant = collector_hil::hil::rt::plant::Plant::new(
        cfg.model.clone(),
        h.integration,
        h.plant.clone(),
    );
    let mut seen = 0.0f64;
    for _ in 0..2000 {
        let out = plant.tick();
        let o = *plant.outputs();
        for f in out.iter() {
            let near = |s: &collector_hil::can::Signal, want: f64| {
                let got = decode(s, &f.data);
                assert!(
                    (got - want).abs() <= s.factor / 2.0 + 1e-9 * want.abs(),
                    "{}: decoded {got}, plant {want}",
                    s.name
                );
            };
            if f.id == ids.plant_motion {
                near(signal::COLLECTOR_DISP, o.collector_disp * 1000.0);
                near(signal::COLLECTOR_VEL, o.collector_vel * 1000.0);
                seen = seen.max((o.collector_disp * 1000.0).abs());
            } else if f.id == ids.plant_rails {
                near(signal::RAIL_DISP_UPPER, o.rail_under[0] * 1000.0);
            }
        }
    }
    assert!(seen > 1.0, "the collector moved {seen} mm");
}
