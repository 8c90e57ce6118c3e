//! The profile's JSON Schema (from the types, by `schemars`) and the reference written
//! from it: every section and field with its type, default and documentation, the field
//! docs of `profile/mod.rs` being the one source. `eisph schema` prints the schema
//! (`profiles/profile.schema.json`, which editors complete against) and `eisph schema
//! --markdown` the reference (`docs/profile.md`); a test keeps both files current.

use serde_json::Value;

/// The JSON Schema of a profile.
pub fn schema() -> Value {
    serde_json::to_value(schemars::schema_for!(super::Profile)).unwrap_or_default()
}

/// The schema as the file editors read, pretty, ending in a newline.
pub fn schema_text() -> String {
    let mut s = serde_json::to_string_pretty(&schema()).unwrap_or_default();
    s.push('\n');
    s
}

/// A `$ref`'s name (`#/$defs/Case` → `Case`).
fn ref_name(r: &str) -> &str {
    r.rsplit('/').next().unwrap_or(r)
}

/// The type of a property as a reader wants it: `number`, `[Case](#case)`, `integer or
/// absent`.
fn type_of(p: &Value) -> String {
    if let Some(r) = p.get("$ref").and_then(Value::as_str) {
        let n = ref_name(r);
        return format!("[{n}](#{})", n.to_lowercase());
    }
    for key in ["anyOf", "oneOf"] {
        if let Some(alts) = p.get(key).and_then(Value::as_array) {
            let parts: Vec<String> = alts
                .iter()
                .map(|a| {
                    if a.get("type").and_then(Value::as_str) == Some("null") {
                        "absent".to_string()
                    } else {
                        type_of(a)
                    }
                })
                .collect();
            return parts.join(" or ");
        }
    }
    let base = match p.get("type") {
        Some(Value::String(t)) => t.clone(),
        Some(Value::Array(ts)) => ts
            .iter()
            .filter_map(Value::as_str)
            .map(|t| if t == "null" { "absent" } else { t })
            .collect::<Vec<_>>()
            .join(" or "),
        _ => "any".to_string(),
    };
    match p.get("items") {
        Some(items) => format!("{base} of {}", type_of(items)),
        None => base,
    }
}

/// One line of text: a doc comment's paragraphs joined (a table cell holds no newline),
/// the bounds it names by their constants written as their values.
fn one_line(s: &str) -> String {
    use super::*;
    let consts: [(&str, String); 11] = [
        ("MAX_NAME_LEN", MAX_NAME_LEN.to_string()),
        ("MAX_PARTITIONS", MAX_PARTITIONS.to_string()),
        ("MAX_DUMMY_LAYERS", MAX_DUMMY_LAYERS.to_string()),
        ("DEFAULT_STEP_LIMIT", format!("{DEFAULT_STEP_LIMIT:e}")),
        ("MAX_RESTART", MAX_RESTART.to_string()),
        ("MAX_ITERATIONS", MAX_ITERATIONS.to_string()),
        ("MAX_SWEEPS", MAX_SWEEPS.to_string()),
        ("MAX_LEVELS", MAX_LEVELS.to_string()),
        ("MAX_INTERP_ELEMENTS", MAX_INTERP_ELEMENTS.to_string()),
        ("MAX_ROW_BLOCKS", MAX_ROW_BLOCKS.to_string()),
        (
            "AUTO_TOLERANCE_FACTOR",
            format!("{AUTO_TOLERANCE_FACTOR:e}"),
        ),
    ];
    let mut t = s.split_whitespace().collect::<Vec<_>>().join(" ");
    for (name, v) in &consts {
        t = t.replace(&format!("[`{name}`]"), v);
    }
    t.replace('|', "\\|")
}

/// The table of an object's properties, in their declared order.
fn fields(def: &Value, out: &mut String) {
    let Some(props) = def.get("properties").and_then(Value::as_object) else {
        return;
    };
    let required: Vec<&str> = def
        .get("required")
        .and_then(Value::as_array)
        .map(|r| r.iter().filter_map(Value::as_str).collect())
        .unwrap_or_default();
    let mut t = crate::table::Table::new(["field", "type", "default", "meaning"]);
    for (name, p) in props {
        // A tagged enum's tag is its variant's name, said above the table.
        if name == "type" && p.get("const").is_some() {
            continue;
        }
        let default = match p.get("default") {
            // A whole section's default: its own fields' defaults, in its table.
            Some(d) if d.is_object() => "its fields' defaults".into(),
            Some(d) => format!("`{d}`"),
            None if required.contains(&name.as_str()) => "required".into(),
            None => "absent".into(),
        };
        let doc = p.get("description").and_then(Value::as_str).unwrap_or("");
        t.row([format!("`{name}`"), type_of(p), default, one_line(doc)]);
    }
    out.push_str(&t.render());
    out.push('\n');
}

/// The values of an enumeration, each with its doc where it has one.
fn variants(def: &Value, out: &mut String) -> bool {
    use std::fmt::Write;
    let alts = def
        .get("oneOf")
        .or_else(|| def.get("anyOf"))
        .and_then(Value::as_array);
    if let Some(vals) = def.get("enum").and_then(Value::as_array) {
        let names: Vec<String> = vals.iter().map(|v| format!("`{v}`")).collect();
        let _ = writeln!(out, "One of {}.\n", names.join(", "));
        return true;
    }
    let Some(alts) = alts else {
        return false;
    };
    for a in alts {
        let doc = a.get("description").and_then(Value::as_str).unwrap_or("");
        let name = a
            .get("const")
            .or_else(|| a.get("enum").and_then(|e| e.get(0)))
            .map(|c| format!("`{c}`"))
            .or_else(|| {
                // A tagged variant: its tag's const names it.
                a.pointer("/properties/type/const")
                    .map(|c| format!("`\"type\": {c}`"))
            })
            .or_else(|| {
                // An untagged one: its type.
                a.get("type")
                    .and_then(Value::as_str)
                    .map(|t| format!("a {t}"))
            })
            .unwrap_or_else(|| "a variant".into());
        let _ = writeln!(out, "- {name}: {}", one_line(doc));
        if a.get("properties").is_some() {
            let mut t = String::new();
            fields(a, &mut t);
            out.push('\n');
            out.push_str(&t);
        }
    }
    out.push('\n');
    true
}

/// The reference in Markdown: the profile's fields, then every section and choice.
pub fn markdown() -> String {
    use std::fmt::Write;
    let s = schema();
    let mut out = String::from(
        "# Profile reference\n\n\
         Written by `eisph schema --markdown` from the field documentation of\n\
         `src/profile/mod.rs`; the JSON Schema that editors complete against is\n\
         `profiles/profile.schema.json` (`eisph schema`). Quantities are non-dimensional:\n\
         lengths in L_ref, velocities in u_ref, times in L_ref/u_ref, densities in ρ_ref.\n\
         Unknown fields are refused; `eisph check PROFILE` checks a profile and the bounds\n\
         that involve more than one field.\n\n## Profile\n\n",
    );
    if let Some(d) = s.get("description").and_then(Value::as_str) {
        let _ = writeln!(out, "{}\n", one_line(d));
    }
    fields(&s, &mut out);
    if let Some(defs) = s.get("$defs").and_then(Value::as_object) {
        for (name, def) in defs {
            let _ = writeln!(out, "## {name}\n");
            if let Some(d) = def.get("description").and_then(Value::as_str) {
                let _ = writeln!(out, "{}\n", one_line(d));
            }
            if !variants(def, &mut out) {
                fields(def, &mut out);
            }
        }
    }
    out
}
