//! Naming where a replayed frame differs from the recorded one: message, signal, value.

use super::Difference;
use crate::can::{self, Frame, Ids, MESSAGES, Message};

fn message_of(ids: &Ids, id: u16) -> Option<&'static Message> {
    MESSAGES.iter().find(|m| ids.of(m.name) == Some(id))
}

fn show(v: f64, unit: &str) -> String {
    if unit.is_empty() {
        format!("{v}")
    } else {
        format!("{v} {unit}")
    }
}

/// Describe how `replayed` differs from `recorded` (same position in tick `tick`).
pub(super) fn difference(
    ids: &Ids,
    tick: u64,
    recorded: Option<&Frame>,
    replayed: Option<&Frame>,
) -> Difference {
    let name = |f: &Frame| {
        message_of(ids, f.id)
            .map(|m| m.name.to_string())
            .unwrap_or_else(|| format!("0x{:03X}", f.id))
    };
    match (recorded, replayed) {
        (Some(a), Some(b)) if a.id == b.id => {
            let m = message_of(ids, a.id);
            let signal = m.and_then(|m| {
                m.signals.iter().find(|s| {
                    can::decode(s, &a.data).to_bits() != can::decode(s, &b.data).to_bits()
                })
            });
            match signal {
                Some(s) if a.len == b.len => Difference {
                    tick,
                    message: name(a),
                    signal: Some(s.name.to_string()),
                    recorded: show(can::decode(s, &a.data), s.unit),
                    replayed: show(can::decode(s, &b.data), s.unit),
                },
                _ => Difference {
                    tick,
                    message: name(a),
                    signal: None,
                    recorded: a.to_string(),
                    replayed: b.to_string(),
                },
            }
        }
        (a, b) => Difference {
            tick,
            message: a.or(b).map(name).unwrap_or_default(),
            signal: None,
            recorded: a
                .map(|f| f.to_string())
                .unwrap_or_else(|| "no frame".into()),
            replayed: b
                .map(|f| f.to_string())
                .unwrap_or_else(|| "no frame".into()),
        },
    }
}
