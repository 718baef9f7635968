//! `--set key=value` overrides, applied to the TOML table before validation.

/// Why a `--set` could not be applied to the table.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OverrideError {
    /// No `=` in the text.
    #[error("expected KEY=VALUE")]
    NoEquals,
    /// A dotted key goes through a value that is not a table.
    #[error("`{0}` is not a table")]
    NotATable(String),
}

/// Set a dotted key in a TOML table from `key=value`.
pub(super) fn apply_override(table: &mut toml::Table, text: &str) -> Result<(), OverrideError> {
    let (key, value) = text.split_once('=').ok_or(OverrideError::NoEquals)?;
    let value_text = value.trim();
    let value: toml::Value = format!("v = {value_text}")
        .parse::<toml::Table>()
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(value_text.to_string()));
    let parts: Vec<&str> = key.trim().split('.').collect();
    let mut cur = table;
    for part in &parts[..parts.len() - 1] {
        let entry = cur
            .entry(part.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        cur = entry
            .as_table_mut()
            .ok_or_else(|| OverrideError::NotATable(part.to_string()))?;
    }
    let leaf = parts[parts.len() - 1];
    // A `--set` of one of two alternatives (the preset's `mass`, the user's `weight`)
    // replaces the other instead of colliding with it.
    if let Some(other) = alternative(key.trim()) {
        cur.remove(other.rsplit('.').next().unwrap_or_default());
    }
    cur.insert(leaf.to_string(), value);
    Ok(())
}

/// Keys that say the same thing two ways, as `(section, one, other)` (either way
/// round); `*` is any single subsection (`collector.upper`).
const ALTERNATIVES: [(&str, &str, &str); 5] = [
    ("collector", "mass", "weight"),
    ("collector", "damping_ratio", "damping"),
    ("collector.*", "damping_ratio", "damping"),
    ("run", "speed", "profile"),
    ("rail_model.irregularity", "measured", "psd"),
];

/// The full key of the alternative to `key` (`collector.weight` → `collector.mass`).
pub(super) fn alternative(key: &str) -> Option<String> {
    let (section, leaf) = key.rsplit_once('.')?;
    ALTERNATIVES.iter().find_map(|&(s, a, b)| {
        let in_section = match s.strip_suffix(".*") {
            Some(parent) => section
                .strip_prefix(parent)
                .and_then(|r| r.strip_prefix('.'))
                .is_some_and(|sub| !sub.is_empty() && !sub.contains('.')),
            None => section == s,
        };
        let other = match leaf {
            l if l == a => b,
            l if l == b => a,
            _ => return None,
        };
        in_section.then(|| format!("{section}.{other}"))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn alternatives_pair_within_their_section_only() {
        assert_eq!(
            alternative("collector.weight").as_deref(),
            Some("collector.mass")
        );
        assert_eq!(
            alternative("collector.mass").as_deref(),
            Some("collector.weight")
        );
        assert_eq!(
            alternative("collector.upper.damping").as_deref(),
            Some("collector.upper.damping_ratio")
        );
        assert_eq!(alternative("run.profile").as_deref(), Some("run.speed"));
        assert_eq!(
            alternative("rail_model.irregularity.psd").as_deref(),
            Some("rail_model.irregularity.measured")
        );
        assert_eq!(alternative("sweep.speed"), None);
        assert_eq!(alternative("collector.upper.lower.damping"), None);
        assert_eq!(alternative("mass"), None);
    }

    #[test]
    fn a_set_of_one_alternative_replaces_the_other() {
        let mut t: toml::Table = "[collector]\nmass = \"10 kg\"\n".parse().unwrap();
        apply_override(&mut t, "collector.weight=\"120 lbf\"").unwrap();
        let c = t["collector"].as_table().unwrap();
        assert!(c.get("mass").is_none(), "{c:?}");
        assert_eq!(c["weight"].as_str(), Some("120 lbf"));
    }
}
