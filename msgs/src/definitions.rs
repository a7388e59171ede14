//! Definition texts of every known type, taken from the interface files, and the rosbag2 schema
//! form built from them (own text, then every nested type once, depth first).

use std::collections::HashSet;

include!(concat!(env!("OUT_DIR"), "/definitions.rs"));

/// Primitive field types of the ROS 2 interface language (no definition of their own).
pub(crate) const PRIMITIVES: &[&str] = &[
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32", "uint32",
    "int64", "uint64", "string", "wstring",
];

/// How many `=` characters rosbag2 writes on the line between the definitions in a schema.
const SEPARATOR_LEN: usize = 80;

/// Why a type name or definition could not be resolved.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SchemaError {
    #[error("`{type_name}` is not a ROS type name of the form pkg/msg/Type")]
    BadTypeName { type_name: String },
    #[error("no definition is known for `{type_name}`")]
    UnknownType { type_name: String },
    #[error("`{parent}` has a field of type `{field_type}`, which resolves to no known type")]
    UnknownDependency { parent: String, field_type: String },
    #[error("line {line_number} of `{type_name}` is neither a field nor a constant: `{line}`")]
    BadLine { type_name: String, line_number: usize, line: String },
}

/// A full ROS type name split into its parts: `sensor_msgs/msg/JointState` is
/// package `sensor_msgs`, kind `msg`, name `JointState`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TypeName<'a> {
    pub package: &'a str,
    pub kind: &'a str,
    pub name: &'a str,
}

impl<'a> TypeName<'a> {
    /// Parses `pkg/kind/Type`; also accepts `pkg/Type` (as in `.msg` fields and schema `MSG:` lines)
    /// as kind `msg`.
    pub fn parse(type_name: &'a str) -> Result<Self, SchemaError> {
        let bad = || SchemaError::BadTypeName { type_name: type_name.to_owned() };
        let parts: Vec<&str> = type_name.split('/').collect();
        let (package, kind, name) = match parts.as_slice() {
            [package, kind, name] => (*package, *kind, *name),
            [package, name] => (*package, "msg", *name),
            _ => return Err(bad()),
        };
        let word = |s: &str| !s.is_empty() && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
        if !word(package) || !word(kind) || !word(name) {
            return Err(bad());
        }
        Ok(TypeName { package, kind, name })
    }

    /// The name as schema `MSG:` lines and `.msg` fields write it: `pkg/Type`.
    pub fn short(&self) -> String {
        format!("{}/{}", self.package, self.name)
    }

    /// The name a schema's `MSG:` line gives this type, as rosbag2 writes it: `pkg/Type` for a
    /// message, the full `pkg/action/Name_Feedback` (or `pkg/srv/...`) for a part of an action or
    /// service. A reader maps `pkg/Type` to `pkg/msg/Type`, so shortening an action part would name
    /// a type that does not exist and change the hash the reader computes from the text.
    pub fn schema_name(&self) -> String {
        if self.kind == "msg" {
            self.short()
        } else {
            format!("{}/{}/{}", self.package, self.kind, self.name)
        }
    }
}

/// The type's own definition text (its `.msg` file, or its section of a `.srv`/`.action` file).
pub fn definition(type_name: &str) -> Option<&'static str> {
    DEFINITIONS.binary_search_by(|(name, _)| (*name).cmp(type_name)).ok().map(|i| DEFINITIONS[i].1)
}

/// Every type with a definition, sorted by name.
pub fn known_types() -> impl Iterator<Item = &'static str> {
    DEFINITIONS.iter().map(|(name, _)| *name)
}

/// One field of a definition, as written: `float64[36] covariance` has type `float64[36]`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldDef<'a> {
    pub field_type: &'a str,
    pub name: &'a str,
}

/// The fields of a definition text in order (constants and comments left out).
pub fn fields<'a>(type_name: &str, text: &'a str) -> Result<Vec<FieldDef<'a>>, SchemaError> {
    let mut out = Vec::new();
    for (index, raw) in text.lines().enumerate() {
        let line = raw.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let mut words = line.split_whitespace();
        let (Some(field_type), Some(rest)) = (words.next(), words.next()) else {
            return Err(SchemaError::BadLine {
                type_name: type_name.to_owned(),
                line_number: index + 1,
                line: raw.to_owned(),
            });
        };
        // `TYPE NAME=VALUE` (spaces around `=` allowed) is a constant, `TYPE NAME [DEFAULT]` a field.
        if is_constant(line) {
            continue;
        }
        out.push(FieldDef { field_type, name: rest });
    }
    Ok(out)
}

/// A line is a constant when an `=` follows the type, as rosidl decides it (string bounds like
/// `string<=5` and array bounds like `[<=3]` are part of the type).
fn is_constant(line: &str) -> bool {
    let mut parts = line.splitn(2, char::is_whitespace);
    let _type = parts.next();
    parts.next().is_some_and(|rest| rest.contains('='))
}

/// The base type of a field type: array brackets and string bounds removed.
pub(crate) fn base_type(field_type: &str) -> &str {
    let no_array = field_type.split('[').next().unwrap_or(field_type);
    no_array.split("<=").next().unwrap_or(no_array)
}

/// Resolves a non-primitive field type written in `parent`'s definition to a known full type name.
/// A full `pkg/kind/Type` is looked up as written; `pkg/Type` is looked up as a message, then as an
/// action or service part; an unqualified `Type` is looked up in the parent's package, and `Header`
/// falls back to `std_msgs/msg/Header` as rosbag2 does.
fn resolve(parent: &TypeName<'_>, base: &str) -> Option<&'static str> {
    let parts: Vec<&str> = base.split('/').collect();
    let (package, kinds, name): (&str, &[&str], &str) = match parts.as_slice() {
        [package, kind, name] => (*package, std::slice::from_ref(kind), *name),
        [package, name] => (*package, &["msg", "action", "srv"], *name),
        _ => (parent.package, &["msg", "action", "srv"], base),
    };
    for kind in kinds {
        let full = format!("{package}/{kind}/{name}");
        if let Ok(i) = DEFINITIONS.binary_search_by(|(n, _)| (*n).cmp(full.as_str())) {
            return Some(DEFINITIONS[i].0);
        }
    }
    if !base.contains('/') && base == "Header" {
        return Some("std_msgs/msg/Header");
    }
    None
}

/// The full types a definition depends on directly, in field order, each once.
pub fn dependencies(type_name: &str) -> Result<Vec<&'static str>, SchemaError> {
    let parsed = TypeName::parse(type_name)?;
    let text = definition(type_name).ok_or_else(|| SchemaError::UnknownType { type_name: type_name.to_owned() })?;
    let mut deps: Vec<&'static str> = Vec::new();
    for field in fields(type_name, text)? {
        let base = base_type(field.field_type);
        if PRIMITIVES.contains(&base) {
            continue;
        }
        let dep = resolve(&parsed, base).ok_or_else(|| SchemaError::UnknownDependency {
            parent: type_name.to_owned(),
            field_type: field.field_type.to_owned(),
        })?;
        if !deps.contains(&dep) {
            deps.push(dep);
        }
    }
    Ok(deps)
}

/// The full definition in the rosbag2 / MCAP `ros2msg` schema form: the type's own text, then each
/// nested type once, depth first, each preceded by a newline, a line of 80 `=` and `MSG: pkg/Type`
/// (`MSG: pkg/action/Name_Feedback` for an action or service part, see [`TypeName::schema_name`]).
pub fn schema_text(type_name: &str) -> Result<String, SchemaError> {
    let own = definition(type_name).ok_or_else(|| SchemaError::UnknownType { type_name: type_name.to_owned() })?;
    let mut out = String::from(own);
    let mut seen: HashSet<&'static str> = HashSet::new();
    append_dependencies(type_name, &mut out, &mut seen)?;
    Ok(out)
}

fn append_dependencies(
    type_name: &str,
    out: &mut String,
    seen: &mut HashSet<&'static str>,
) -> Result<(), SchemaError> {
    for dep in dependencies(type_name)? {
        if !seen.insert(dep) {
            continue;
        }
        let text = definition(dep).ok_or_else(|| SchemaError::UnknownType { type_name: dep.to_owned() })?;
        let name = TypeName::parse(dep)?.schema_name();
        out.push('\n');
        out.extend(std::iter::repeat_n('=', SEPARATOR_LEN));
        out.push_str("\nMSG: ");
        out.push_str(&name);
        out.push('\n');
        out.push_str(text);
        append_dependencies(dep, out, seen)?;
    }
    Ok(())
}
