//! ROS 2 type hashes (`RIHS01_<sha256>`, REP 2011) computed from the embedded definitions, as
//! rosidl_generator_type_description computes them: rosbag2 stores them per topic
//! (`topic_type_hash`), and Jazzy-and-later peers announce them in discovery.

use crate::definitions::{base_type, definition, dependencies, fields, SchemaError, PRIMITIVES};

/// The `RIHS01_...` hash of a type: SHA-256 of the JSON of its type description (own fields, then
/// every referenced type sorted by name; default values left out) in rosidl's exact formatting.
pub fn type_hash(type_name: &str) -> Result<String, SchemaError> {
    let mut referenced: Vec<&'static str> = Vec::new();
    let mut queue = dependencies(type_name)?;
    while let Some(dep) = queue.pop() {
        if !referenced.contains(&dep) {
            referenced.push(dep);
            queue.extend(dependencies(dep)?);
        }
    }
    referenced.sort_unstable();

    let mut json = String::from("{\"type_description\": ");
    describe(type_name, &mut json)?;
    json.push_str(", \"referenced_type_descriptions\": [");
    for (i, dep) in referenced.iter().enumerate() {
        if i > 0 {
            json.push_str(", ");
        }
        describe(dep, &mut json)?;
    }
    json.push_str("]}");
    let digest = sha256(json.as_bytes());
    Ok(format!("RIHS01_{}", digest.iter().map(|b| format!("{b:02x}")).collect::<String>()))
}

/// Appends `{"type_name": ..., "fields": [...]}` for one type.
fn describe(type_name: &str, out: &mut String) -> Result<(), SchemaError> {
    let text = definition(type_name).ok_or_else(|| SchemaError::UnknownType { type_name: type_name.to_owned() })?;
    let deps = dependencies(type_name)?;
    let mut field_list = fields(type_name, text)?
        .into_iter()
        .map(|f| field_type(type_name, f.field_type, &deps).map(|t| (f.name.to_owned(), t)))
        .collect::<Result<Vec<_>, _>>()?;
    if field_list.is_empty() {
        // The IDL form of an empty message has this one member, and the hash is taken from the IDL.
        field_list.push(("structure_needs_at_least_one_member".into(), FieldType { id: 3, ..FieldType::default() }));
    }
    out.push_str(&format!("{{\"type_name\": \"{type_name}\", \"fields\": ["));
    for (i, (name, t)) in field_list.iter().enumerate() {
        if i > 0 {
            out.push_str(", ");
        }
        out.push_str(&format!(
            "{{\"name\": \"{name}\", \"type\": {{\"type_id\": {}, \"capacity\": {}, \"string_capacity\": {}, \"nested_type_name\": \"{}\"}}}}",
            t.id, t.capacity, t.string_capacity, t.nested
        ));
    }
    out.push_str("]}");
    Ok(())
}

#[derive(Debug, Default)]
struct FieldType {
    id: u32,
    capacity: u64,
    string_capacity: u64,
    nested: &'static str,
}

/// A `.msg` field type as type_description_interfaces/FieldType describes it.
fn field_type(parent: &str, field_type: &str, deps: &[&'static str]) -> Result<FieldType, SchemaError> {
    let bad = || SchemaError::UnknownDependency { parent: parent.to_owned(), field_type: field_type.to_owned() };
    let base = base_type(field_type);
    let string_capacity: u64 = match base_and_bound(field_type) {
        Some(bound) => bound.parse().map_err(|_| bad())?,
        None => 0,
    };
    let (mut id, nested) = match base {
        "int8" => (2, ""),
        "uint8" | "char" => (3, ""),
        "int16" => (4, ""),
        "uint16" => (5, ""),
        "int32" => (6, ""),
        "uint32" => (7, ""),
        "int64" => (8, ""),
        "uint64" => (9, ""),
        "float32" => (10, ""),
        "float64" => (11, ""),
        "bool" => (15, ""),
        "byte" => (16, ""),
        "string" if string_capacity > 0 => (21, ""),
        "wstring" if string_capacity > 0 => (22, ""),
        "string" => (17, ""),
        "wstring" => (18, ""),
        _ if PRIMITIVES.contains(&base) => return Err(bad()),
        // Nested: the dependency this field resolved to (same resolution as the schema text).
        _ => (1, *deps.iter().find(|d| resolves_to(base, d)).ok_or_else(bad)?),
    };
    let mut capacity = 0;
    if let Some(start) = field_type.find('[') {
        let inside = field_type[start + 1..].trim_end_matches(']');
        if let Some(max) = inside.strip_prefix("<=") {
            id += 96;
            capacity = max.parse().map_err(|_| bad())?;
        } else if inside.is_empty() {
            id += 144;
        } else {
            id += 48;
            capacity = inside.parse().map_err(|_| bad())?;
        }
    }
    Ok(FieldType { id, capacity, string_capacity, nested })
}

/// The `N` of `string<=N` (before any array brackets).
fn base_and_bound(field_type: &str) -> Option<&str> {
    let no_array = field_type.split('[').next()?;
    no_array.split_once("<=").map(|(_, bound)| bound)
}

/// Whether a field's base type (`Point`, `geometry_msgs/Point`, `rcp_msgs/action/Walk_Feedback`,
/// `Header`) names the full type `dep`.
fn resolves_to(base: &str, dep: &str) -> bool {
    let dep_name = dep.rsplit('/').next().unwrap_or(dep);
    match base.matches('/').count() {
        0 => dep_name == base,
        1 => base.split_once('/').is_some_and(|(package, name)| dep.starts_with(&format!("{package}/")) && dep_name == name),
        _ => dep == base,
    }
}

/// SHA-256 (FIPS 180-4). Type hashes are identities, not secrets; a dozen lines here avoid a
/// dependency, and the tests check the result against the hashes the ROS wheels ship.
fn sha256(data: &[u8]) -> [u8; 32] {
    const K: [u32; 64] = [
        0x428a2f98, 0x71374491, 0xb5c0fbcf, 0xe9b5dba5, 0x3956c25b, 0x59f111f1, 0x923f82a4, 0xab1c5ed5, 0xd807aa98,
        0x12835b01, 0x243185be, 0x550c7dc3, 0x72be5d74, 0x80deb1fe, 0x9bdc06a7, 0xc19bf174, 0xe49b69c1, 0xefbe4786,
        0x0fc19dc6, 0x240ca1cc, 0x2de92c6f, 0x4a7484aa, 0x5cb0a9dc, 0x76f988da, 0x983e5152, 0xa831c66d, 0xb00327c8,
        0xbf597fc7, 0xc6e00bf3, 0xd5a79147, 0x06ca6351, 0x14292967, 0x27b70a85, 0x2e1b2138, 0x4d2c6dfc, 0x53380d13,
        0x650a7354, 0x766a0abb, 0x81c2c92e, 0x92722c85, 0xa2bfe8a1, 0xa81a664b, 0xc24b8b70, 0xc76c51a3, 0xd192e819,
        0xd6990624, 0xf40e3585, 0x106aa070, 0x19a4c116, 0x1e376c08, 0x2748774c, 0x34b0bcb5, 0x391c0cb3, 0x4ed8aa4a,
        0x5b9cca4f, 0x682e6ff3, 0x748f82ee, 0x78a5636f, 0x84c87814, 0x8cc70208, 0x90befffa, 0xa4506ceb, 0xbef9a3f7,
        0xc67178f2,
    ];
    let mut h: [u32; 8] =
        [0x6a09e667, 0xbb67ae85, 0x3c6ef372, 0xa54ff53a, 0x510e527f, 0x9b05688c, 0x1f83d9ab, 0x5be0cd19];
    let mut message = data.to_vec();
    message.push(0x80);
    while message.len() % 64 != 56 {
        message.push(0);
    }
    message.extend(((data.len() as u64).wrapping_mul(8)).to_be_bytes());
    for block in message.chunks_exact(64) {
        let mut w = [0u32; 64];
        for (i, word) in block.chunks_exact(4).enumerate() {
            w[i] = u32::from_be_bytes([word[0], word[1], word[2], word[3]]);
        }
        for i in 16..64 {
            let s0 = w[i - 15].rotate_right(7) ^ w[i - 15].rotate_right(18) ^ (w[i - 15] >> 3);
            let s1 = w[i - 2].rotate_right(17) ^ w[i - 2].rotate_right(19) ^ (w[i - 2] >> 10);
            w[i] = w[i - 16].wrapping_add(s0).wrapping_add(w[i - 7]).wrapping_add(s1);
        }
        let [mut a, mut b, mut c, mut d, mut e, mut f, mut g, mut hh] = h;
        for i in 0..64 {
            let s1 = e.rotate_right(6) ^ e.rotate_right(11) ^ e.rotate_right(25);
            let ch = (e & f) ^ (!e & g);
            let t1 = hh.wrapping_add(s1).wrapping_add(ch).wrapping_add(K[i]).wrapping_add(w[i]);
            let s0 = a.rotate_right(2) ^ a.rotate_right(13) ^ a.rotate_right(22);
            let maj = (a & b) ^ (a & c) ^ (b & c);
            let t2 = s0.wrapping_add(maj);
            hh = g;
            g = f;
            f = e;
            e = d.wrapping_add(t1);
            d = c;
            c = b;
            b = a;
            a = t1.wrapping_add(t2);
        }
        for (state, add) in h.iter_mut().zip([a, b, c, d, e, f, g, hh]) {
            *state = state.wrapping_add(add);
        }
    }
    let mut out = [0u8; 32];
    for (chunk, word) in out.chunks_exact_mut(4).zip(h) {
        chunk.copy_from_slice(&word.to_be_bytes());
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hex(bytes: &[u8]) -> String {
        bytes.iter().map(|b| format!("{b:02x}")).collect()
    }

    #[test]
    fn sha256_matches_the_standard_test_vectors() {
        assert_eq!(hex(&sha256(b"")), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
        assert_eq!(hex(&sha256(b"abc")), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
        assert_eq!(
            hex(&sha256(b"abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq")),
            "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1"
        );
    }
}
