//! Documentation of every preset field, taken from the doc comments of the `Config` structs
//! themselves (the sources are embedded at compile time and parsed), so the workbench's
//! tooltips and the code can never disagree.

use std::collections::BTreeMap;

/// What the workbench needs to know about one preset field.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldDoc {
    /// Section of the preset (`binarize`, `grouping`, ...).
    pub section: String,
    /// Field name inside the section.
    pub name: String,
    /// The field's doc comment, lines joined with spaces.
    pub doc: String,
    /// The Rust type as written (`f64`, `usize`, `ThresholdMode`, ...).
    pub rust_type: String,
    /// The unit read off the field name's suffix (`px`, `mm`, `deg`, ...), empty when none.
    pub unit: &'static str,
    /// For enum fields: the values allowed in the JSON (snake_case variant names).
    pub choices: Vec<String>,
}

impl FieldDoc {
    /// Whether the field holds a whole number.
    #[must_use]
    pub fn is_integer(&self) -> bool {
        matches!(
            self.rust_type.as_str(),
            "u8" | "u16" | "u32" | "u64" | "usize" | "i32" | "i64"
        )
    }

    /// `section.name`.
    #[must_use]
    pub fn path(&self) -> String {
        format!("{}.{}", self.section, self.name)
    }
}

/// (section, struct name, source) for every part of a preset.
const SOURCES: [(&str, &str, &str); 9] = [
    ("spring", "SpringSpec", include_str!("spring/mod.rs")),
    (
        "binarize",
        "BinarizeConfig",
        include_str!("vision/binarize.rs"),
    ),
    (
        "highlights",
        "HighlightConfig",
        include_str!("vision/highlights.rs"),
    ),
    (
        "grouping",
        "GroupingConfig",
        include_str!("vision/grouping.rs"),
    ),
    (
        "ellipse",
        "EllipseConfig",
        include_str!("vision/ellipse.rs"),
    ),
    ("stereo", "StereoConfig", include_str!("vision/stereo.rs")),
    ("pose", "PoseConfig", include_str!("vision/pose/mod.rs")),
    ("grasp", "GraspConfig", include_str!("vision/grasp.rs")),
    (
        "gripper",
        "GripperConfig",
        include_str!("workcell/gripper.rs"),
    ),
];

/// The unit a field name ends in.
#[must_use]
pub fn unit_of(name: &str) -> &'static str {
    const SUFFIXES: [(&str, &str); 10] = [
        ("_px_per_deg", "px/deg"),
        ("_mm2", "mm²"),
        ("_per_deg", "1/deg"),
        ("_px", "px"),
        ("_mm", "mm"),
        ("_deg", "deg"),
        ("_rad", "rad"),
        ("_ms", "ms"),
        ("_s", "s"),
        ("_percent", "%"),
    ];
    SUFFIXES
        .iter()
        .find(|(suffix, _)| name.ends_with(suffix))
        .map_or("", |(_, unit)| unit)
}

/// The body lines of `pub struct|enum <name> {` ... `}` in `source`.
fn body<'a>(source: &'a str, keyword: &str, name: &str) -> Vec<&'a str> {
    let header = format!("pub {keyword} {name} {{");
    let mut lines = source.lines();
    let mut out = Vec::new();
    if lines.by_ref().any(|l| l.trim() == header) {
        for line in lines {
            if line.trim() == "}" {
                break;
            }
            out.push(line);
        }
    }
    out
}

fn snake_case(name: &str) -> String {
    let mut out = String::new();
    for (i, c) in name.chars().enumerate() {
        if c.is_uppercase() {
            if i > 0 {
                out.push('_');
            }
            out.extend(c.to_lowercase());
        } else {
            out.push(c);
        }
    }
    out
}

/// Variant names of `pub enum <name>` in any of the sources, snake_case.
fn variants(name: &str) -> Vec<String> {
    SOURCES
        .iter()
        .map(|(_, _, src)| body(src, "enum", name))
        .find(|b| !b.is_empty())
        .unwrap_or_default()
        .iter()
        .map(|l| l.trim())
        .filter(|l| !l.starts_with("//") && !l.starts_with('#') && !l.is_empty())
        .filter_map(|l| {
            let ident: String = l
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_')
                .collect();
            (!ident.is_empty()).then(|| snake_case(&ident))
        })
        .collect()
}

/// Every documented field of every section, keyed by `section.name`.
#[must_use]
pub fn field_docs() -> BTreeMap<String, FieldDoc> {
    let mut out = BTreeMap::new();
    for (section, struct_name, source) in SOURCES {
        let mut doc = Vec::new();
        for line in body(source, "struct", struct_name) {
            let t = line.trim();
            if let Some(text) = t.strip_prefix("///") {
                doc.push(text.trim().to_owned());
                continue;
            }
            let Some(decl) = t.strip_prefix("pub ") else {
                if !t.starts_with('#') {
                    doc.clear();
                }
                continue;
            };
            let Some((name, ty)) = decl.split_once(':') else {
                continue;
            };
            let (name, ty) = (name.trim(), ty.trim().trim_end_matches(',').trim());
            let is_enum = ty.chars().next().is_some_and(char::is_uppercase);
            let field = FieldDoc {
                section: section.to_owned(),
                name: name.to_owned(),
                doc: doc.join(" "),
                rust_type: ty.to_owned(),
                unit: unit_of(name),
                choices: if is_enum { variants(ty) } else { Vec::new() },
            };
            out.insert(field.path(), field);
            doc.clear();
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::Params;

    #[test]
    fn every_preset_field_has_a_doc_and_enums_list_their_values() {
        let docs = field_docs();
        let json = serde_json::to_value(Params::paper()).unwrap();
        let mut leaves = 0;
        for (section, value) in json.as_object().unwrap() {
            let Some(fields) = value.as_object() else {
                continue; // name, description
            };
            for (name, value) in fields {
                let path = format!("{section}.{name}");
                let doc = docs
                    .get(&path)
                    .unwrap_or_else(|| panic!("no doc for {path}"));
                assert!(doc.doc.len() > 10, "{path}: {:?}", doc.doc);
                if let Some(s) = value.as_str() {
                    assert!(
                        doc.choices.iter().any(|c| c == s),
                        "{path}: {:?}",
                        doc.choices
                    );
                }
                if value.is_u64() && !doc.is_integer() {
                    // A float field that happens to hold a whole number is fine; an integer
                    // field must never be shown as a float.
                    assert!(doc.rust_type == "f64", "{path}: {}", doc.rust_type);
                }
                leaves += 1;
            }
        }
        assert!(leaves > 50, "{leaves}");
        assert_eq!(docs["binarize.mode"].choices, ["fixed", "auto"]);
        assert_eq!(docs["grouping.max_spacing_px"].unit, "px");
        assert_eq!(docs["pose.parallax_a_px_per_deg"].unit, "px/deg");
        assert_eq!(docs["pose.end_turns_min_margin_mm2"].unit, "mm²");
        assert!(docs["highlights.min_area_px"].doc.contains("noise"));
    }
}
