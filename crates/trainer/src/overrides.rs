//! `--set section.key=value` overrides of a TOML document.

use fairl_mdp::error::InvalidSetting;
use fairl_mdp::invalid;
use serde::Deserialize;

use crate::model_config::ModelKind;

/// Sets the dotted `key` of `table` to `value`. The value is read as TOML (`50`, `0.1`, `true`,
/// `[64, 64]`, `"max"`), and as a plain string when it is not valid TOML (`--set irl.backup=gsoft`).
/// An empty value (`--set model.reward_hidden=`) removes the key, so that its default applies: a
/// base config's key that another setting makes meaningless (a reward head's size under joint
/// heads) can be taken out instead of being refused. Setting `model.kind` to another family drops
/// the previous family's keys ([`ModelKind::retain_own_keys`]).
pub fn apply(table: &mut toml::Table, assignment: &str) -> Result<(), InvalidSetting> {
    let (key, raw) = assignment
        .split_once('=')
        .ok_or_else(|| "expected section.key=value".to_string())?;
    let key = key.trim();
    if key.is_empty() || key.split('.').any(|p| p.trim().is_empty()) {
        return Err(invalid!("`{key}` is not a dotted key such as train.epochs"));
    }
    let mut parts: Vec<&str> = key.split('.').map(str::trim).collect();
    let last = parts.pop().expect("split yields at least one part");
    if raw.trim().is_empty() {
        let mut at = Some(table);
        for p in parts {
            at = at
                .and_then(|t| t.get_mut(p))
                .and_then(toml::Value::as_table_mut);
        }
        if let Some(t) = at {
            t.remove(last);
        }
        return Ok(());
    }
    let value = parse_value(raw.trim());
    let family_change = switched_model_kind(table, &parts, last, &value);
    let mut at = table;
    for p in &parts {
        at = at
            .entry(p.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()))
            .as_table_mut()
            .ok_or_else(|| invalid!("`{p}` in `{key}` is not a table"))?;
    }
    at.insert(last.to_string(), value);
    if let Some(kind) = family_change {
        kind.retain_own_keys(at);
    }
    Ok(())
}

/// The new family when the assignment `parts.last = value` sets `model.kind` to another family
/// than the document's (`mlp` when it has none).
fn switched_model_kind(
    table: &toml::Table,
    parts: &[&str],
    last: &str,
    value: &toml::Value,
) -> Option<ModelKind> {
    if parts != ["model"] || last != "kind" {
        return None;
    }
    let new = ModelKind::deserialize(value.clone()).ok()?;
    let old = match table.get("model").and_then(toml::Value::as_table) {
        None => ModelKind::Mlp,
        Some(model) => ModelKind::of_table(model)?,
    };
    (new != old).then_some(new)
}

fn parse_value(raw: &str) -> toml::Value {
    let doc = format!("v = {raw}");
    match toml::from_str::<toml::Table>(&doc) {
        Ok(mut t) => t
            .remove("v")
            .unwrap_or_else(|| toml::Value::String(raw.into())),
        Err(_) => toml::Value::String(raw.to_string()),
    }
}

/// Parses the TOML document `text` as `T` after applying `overrides` and then `layer` (defaults
/// layered under the user's keys, e.g. the clinical MLP's sizes): the one way every config file
/// of fairl is read. An error names the place: toml's line and key when the file alone is wrong,
/// otherwise the `--set` argument to blame ([`culprit`]).
pub fn parse_document<T: serde::de::DeserializeOwned>(
    text: &str,
    overrides: &[String],
    layer: impl Fn(&mut toml::Table),
) -> Result<T, InvalidSetting> {
    parse_layered(text, overrides, layer).map_err(|e| InvalidSetting(in_words(&e.0)))
}

/// serde's type names in a message, in words a user knows: `expected usize` becomes `expected a
/// whole number (0 or more)`, `expected f64` `expected a number`.
pub fn in_words(message: &str) -> String {
    const WORDS: [(&str, &str); 10] = [
        ("expected usize", "expected a whole number (0 or more)"),
        ("expected u64", "expected a whole number (0 or more)"),
        ("expected u32", "expected a whole number (0 or more)"),
        ("expected u16", "expected a whole number (0 or more)"),
        ("expected u8", "expected a whole number (0 or more)"),
        ("expected i64", "expected a whole number"),
        ("expected i32", "expected a whole number"),
        ("expected f64", "expected a number"),
        ("expected f32", "expected a number"),
        ("expected a boolean", "expected true or false"),
    ];
    let mut out = message.to_string();
    for (serde, words) in WORDS {
        out = out.replace(serde, words);
    }
    out.replace(
        "invalid type: floating point",
        "invalid type: the decimal number",
    )
    .replace("invalid type: string", "invalid type: the text")
}

fn parse_layered<T: serde::de::DeserializeOwned>(
    text: &str,
    overrides: &[String],
    layer: impl Fn(&mut toml::Table),
) -> Result<T, InvalidSetting> {
    let mut table: toml::Table = toml::from_str(text).map_err(|e| e.to_string())?;
    for o in overrides {
        apply(&mut table, o).map_err(|m| invalid!("--set {o}: {m}"))?;
    }
    layer(&mut table);
    match toml::Value::Table(table).try_into::<T>() {
        Ok(parsed) => Ok(parsed),
        // The layered defaults are valid keys, so an error is the file's or an override's.
        Err(merged) => Err(match toml::from_str::<T>(text) {
            Err(in_file) => InvalidSetting(in_file.to_string()),
            Ok(_) => InvalidSetting(culprit::<T>(text, overrides).unwrap_or_else(|| {
                format!("after the --set overrides: {}", merged.message().trim())
            })),
        }),
    }
}

/// The message for the first of `overrides` after which the document `text` no longer
/// deserialises as `T`, naming that `--set` argument: an unknown key with the closest known one
/// (`--set train.epoch=50: unknown key train.epoch; did you mean train.epochs?`), or serde's
/// reason with a hint for lists. `None` when `text` alone fails, or no single override is to
/// blame.
pub fn culprit<T: serde::de::DeserializeOwned>(text: &str, overrides: &[String]) -> Option<String> {
    let mut table: toml::Table = toml::from_str(text).ok()?;
    toml::from_str::<T>(text).ok()?;
    for o in overrides {
        apply(&mut table, o).ok()?;
        let merged = toml::to_string(&table).ok()?;
        let Err(e) = toml::from_str::<T>(&merged) else {
            continue;
        };
        let key = o.split_once('=').map_or(o.as_str(), |(k, _)| k.trim());
        return Some(format!(
            "--set {o}: {}",
            in_words(&explain(key, e.message()))
        ));
    }
    None
}

/// serde's `message` about the override of `key`, in the user's terms.
fn explain(key: &str, message: &str) -> String {
    if let Some(rest) = message.strip_prefix("unknown field `") {
        let (field, rest) = rest.split_once('`').unwrap_or((rest, ""));
        let known: Vec<&str> = rest.split('`').skip(1).step_by(2).collect();
        // The unknown field sits where it is named in the key: a misspelt section
        // (`trian.learning_rate`) is unknown at the top, a misspelt key inside its section.
        let parts: Vec<&str> = key.split('.').collect();
        let at = parts
            .iter()
            .position(|p| *p == field)
            .unwrap_or(parts.len().saturating_sub(1));
        let section = parts[..at].join(".");
        let full = |name: &str| {
            if section.is_empty() {
                name.to_string()
            } else {
                format!("{section}.{name}")
            }
        };
        // The family of a foreign [model] key, when model_config named it.
        let family = rest.find(" (model.").map_or("", |at| &rest[at..]);
        let mut out = format!("unknown key {}{family}", full(field));
        match known.iter().min_by_key(|k| edit_distance(field, k)) {
            Some(best) if edit_distance(field, best) <= 2 => {
                out.push_str(&format!("; did you mean {}?", full(best)));
            }
            _ if !known.is_empty() => {
                out.push_str(&format!("; known keys: {}", known.join(", ")));
            }
            _ => {}
        }
        return out;
    }
    if message.contains("expected a sequence") {
        return format!("{message}; write a list, e.g. {key}=[64, 64]");
    }
    message.to_string()
}

/// Levenshtein distance of two short names.
fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut previous = row[0];
        row[0] = i + 1;
        for (j, &cb) in b.iter().enumerate() {
            let substitute = previous + usize::from(ca != cb);
            previous = row[j + 1];
            row[j + 1] = substitute.min(row[j] + 1).min(previous + 1);
        }
    }
    row[b.len()]
}
