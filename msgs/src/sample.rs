//! Sample values for any message type, with every field set to a different non-default value.
//!
//! Tests use them so that a field written in the wrong order or with the wrong width shows up as
//! a changed value rather than passing unnoticed among zeros. The values come from a serde
//! deserializer that fabricates data, so no type needs sample code of its own.

use serde::de::{self, DeserializeOwned, DeserializeSeed, Deserializer, IntoDeserializer, SeqAccess, Visitor};

/// Why no sample could be made (the type uses a serde feature messages do not have).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SampleError {
    #[error("cannot make a sample value: {reason}")]
    Unsupported { reason: String },
}

impl de::Error for SampleError {
    fn custom<T: std::fmt::Display>(msg: T) -> Self {
        SampleError::Unsupported { reason: msg.to_string() }
    }
}

/// Number of elements in every sample sequence.
const SEQUENCE_LEN: usize = 2;

/// A value of `T` whose fields all differ; `seed` shifts every value, so two seeds give two
/// different samples.
pub fn sample<T: DeserializeOwned>(seed: u32) -> Result<T, SampleError> {
    let mut sampler = Sampler { counter: seed.wrapping_mul(1009).wrapping_add(1) };
    T::deserialize(&mut sampler)
}

struct Sampler {
    counter: u32,
}

impl Sampler {
    fn next(&mut self) -> u32 {
        let n = self.counter;
        self.counter = self.counter.wrapping_add(1);
        n
    }
}

/// Hands out `remaining` elements, each a fresh sample.
struct Elements<'a> {
    sampler: &'a mut Sampler,
    remaining: usize,
}

impl<'de> SeqAccess<'de> for Elements<'_> {
    type Error = SampleError;

    fn next_element_seed<S: DeserializeSeed<'de>>(&mut self, seed: S) -> Result<Option<S::Value>, SampleError> {
        if self.remaining == 0 {
            return Ok(None);
        }
        self.remaining -= 1;
        seed.deserialize(&mut *self.sampler).map(Some)
    }

    fn size_hint(&self) -> Option<usize> {
        Some(self.remaining)
    }
}

/// Integer samples fill the upper bytes of their width too, so that a field declared narrower or
/// wider than its definition cannot pass as the right value followed by alignment padding.
macro_rules! sample_int {
    ($($method:ident => $visit:ident($ty:ty, $value:expr)),* $(,)?) => {
        $(
            fn $method<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, SampleError> {
                let n = self.next();
                let value: $ty = $value(n);
                visitor.$visit(value)
            }
        )*
    };
}

impl<'de> Deserializer<'de> for &mut Sampler {
    type Error = SampleError;

    // Every value stays positive and in range for its type: `n % k + 1` keeps the top part non-zero.
    sample_int! {
        deserialize_i8 => visit_i8(i8, |n: u32| (n % 100 + 1) as i8),
        deserialize_u8 => visit_u8(u8, |n: u32| (n % 250 + 1) as u8),
        deserialize_i16 => visit_i16(i16, |n: u32| (((n % 100 + 1) << 8) | (n & 0xff)) as i16),
        deserialize_u16 => visit_u16(u16, |n: u32| (((n % 250 + 1) << 8) | (n & 0xff)) as u16),
        deserialize_i32 => visit_i32(i32, |n: u32| (((n % 30_000 + 1) << 16) | (n & 0xffff)) as i32),
        deserialize_u32 => visit_u32(u32, |n: u32| ((n % 65_000 + 1) << 16) | (n & 0xffff)),
        deserialize_i64 => visit_i64(i64, |n: u32| (i64::from(n % 30_000 + 1) << 32) | i64::from(n)),
        deserialize_u64 => visit_u64(u64, |n: u32| (u64::from(n % 65_000 + 1) << 48) | u64::from(n)),
    }

    fn deserialize_any<V: Visitor<'de>>(self, _visitor: V) -> Result<V::Value, SampleError> {
        Err(SampleError::Unsupported { reason: "self-describing (untyped) field".into() })
    }

    fn deserialize_bool<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, SampleError> {
        visitor.visit_bool(self.next() % 2 == 1)
    }

    fn deserialize_f32<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, SampleError> {
        // Exactly representable, so text formats (JSON) carry it unchanged.
        visitor.visit_f32((self.next() % 100_000) as f32 + 0.25)
    }

    fn deserialize_f64<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, SampleError> {
        visitor.visit_f64(f64::from(self.next()) + 0.5)
    }

    fn deserialize_char<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, SampleError> {
        visitor.visit_char(char::from(b'a' + (self.next() % 26) as u8))
    }

    fn deserialize_str<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, SampleError> {
        self.deserialize_string(visitor)
    }

    fn deserialize_string<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, SampleError> {
        // A non-ASCII character checks that lengths count UTF-8 bytes.
        visitor.visit_string(format!("s{}-é", self.next()))
    }

    fn deserialize_bytes<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, SampleError> {
        self.deserialize_byte_buf(visitor)
    }

    fn deserialize_byte_buf<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, SampleError> {
        let start = self.next();
        visitor.visit_byte_buf((0..3).map(|i| (start.wrapping_add(i) % 256) as u8).collect())
    }

    fn deserialize_option<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, SampleError> {
        visitor.visit_some(self)
    }

    fn deserialize_unit<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, SampleError> {
        visitor.visit_unit()
    }

    fn deserialize_unit_struct<V: Visitor<'de>>(self, _name: &'static str, visitor: V) -> Result<V::Value, SampleError> {
        visitor.visit_unit()
    }

    fn deserialize_newtype_struct<V: Visitor<'de>>(self, _name: &'static str, visitor: V) -> Result<V::Value, SampleError> {
        visitor.visit_newtype_struct(self)
    }

    fn deserialize_seq<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, SampleError> {
        visitor.visit_seq(Elements { sampler: self, remaining: SEQUENCE_LEN })
    }

    fn deserialize_tuple<V: Visitor<'de>>(self, len: usize, visitor: V) -> Result<V::Value, SampleError> {
        visitor.visit_seq(Elements { sampler: self, remaining: len })
    }

    fn deserialize_tuple_struct<V: Visitor<'de>>(
        self,
        _name: &'static str,
        len: usize,
        visitor: V,
    ) -> Result<V::Value, SampleError> {
        visitor.visit_seq(Elements { sampler: self, remaining: len })
    }

    fn deserialize_map<V: Visitor<'de>>(self, _visitor: V) -> Result<V::Value, SampleError> {
        Err(SampleError::Unsupported { reason: "maps have no ROS 2 equivalent".into() })
    }

    fn deserialize_struct<V: Visitor<'de>>(
        self,
        _name: &'static str,
        fields: &'static [&'static str],
        visitor: V,
    ) -> Result<V::Value, SampleError> {
        visitor.visit_seq(Elements { sampler: self, remaining: fields.len() })
    }

    fn deserialize_enum<V: Visitor<'de>>(
        self,
        _name: &'static str,
        variants: &'static [&'static str],
        visitor: V,
    ) -> Result<V::Value, SampleError> {
        match variants.first() {
            Some(first) => visitor.visit_enum((*first).into_deserializer()),
            None => Err(SampleError::Unsupported { reason: "enum without variants".into() }),
        }
    }

    fn deserialize_identifier<V: Visitor<'de>>(self, _visitor: V) -> Result<V::Value, SampleError> {
        Err(SampleError::Unsupported { reason: "identifier outside a struct".into() })
    }

    fn deserialize_ignored_any<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, SampleError> {
        visitor.visit_unit()
    }
}

/// The fields of a struct type in declaration order (the order CDR follows), each with its type in
/// `.msg` spelling as the serde data model shows it: `uint32`, `string`, `float64[]`, `uint8[16]`;
/// nested messages are `struct` (with `[]` or `[N]` when in arrays).
pub fn serde_fields<T: DeserializeOwned>() -> Result<Vec<(&'static str, String)>, SampleError> {
    let mut sampler = Sampler { counter: 1 };
    let mut top = TopLevel { sampler: &mut sampler, fields: None };
    T::deserialize(&mut top)?;
    top.fields.ok_or_else(|| SampleError::Unsupported { reason: "not a struct".into() })
}

/// Deserializes the outer struct, probing each field's shape.
struct TopLevel<'a> {
    sampler: &'a mut Sampler,
    fields: Option<Vec<(&'static str, String)>>,
}

impl<'de> Deserializer<'de> for &mut TopLevel<'_> {
    type Error = SampleError;

    fn deserialize_struct<V: Visitor<'de>>(
        self,
        _name: &'static str,
        fields: &'static [&'static str],
        visitor: V,
    ) -> Result<V::Value, SampleError> {
        let mut shapes = Vec::new();
        let value = visitor.visit_seq(ProbedFields { sampler: self.sampler, names: fields, shapes: &mut shapes })?;
        self.fields = Some(shapes);
        Ok(value)
    }

    fn deserialize_any<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, SampleError> {
        (&mut *self.sampler).deserialize_any(visitor)
    }

    serde::forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string bytes byte_buf option
        unit unit_struct newtype_struct seq tuple tuple_struct map enum identifier ignored_any
    }
}

struct ProbedFields<'a, 'b> {
    sampler: &'a mut Sampler,
    names: &'static [&'static str],
    shapes: &'b mut Vec<(&'static str, String)>,
}

impl<'de> SeqAccess<'de> for ProbedFields<'_, '_> {
    type Error = SampleError;

    fn next_element_seed<S: DeserializeSeed<'de>>(&mut self, seed: S) -> Result<Option<S::Value>, SampleError> {
        let Some(name) = self.names.get(self.shapes.len()) else {
            return Ok(None);
        };
        let mut shape = String::new();
        let value = seed.deserialize(&mut Probe { sampler: self.sampler, shape: &mut shape })?;
        self.shapes.push((name, shape));
        Ok(Some(value))
    }
}

/// Records the shape of one value while the sampler produces it.
struct Probe<'a, 'b> {
    sampler: &'a mut Sampler,
    shape: &'b mut String,
}

macro_rules! probe_primitive {
    ($($method:ident => $ros:literal),* $(,)?) => {
        $(
            fn $method<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, SampleError> {
                self.shape.push_str($ros);
                (&mut *self.sampler).$method(visitor)
            }
        )*
    };
}

impl<'de> Deserializer<'de> for &mut Probe<'_, '_> {
    type Error = SampleError;

    probe_primitive! {
        deserialize_bool => "bool",
        deserialize_i8 => "int8",
        deserialize_i16 => "int16",
        deserialize_i32 => "int32",
        deserialize_i64 => "int64",
        deserialize_u8 => "uint8",
        deserialize_u16 => "uint16",
        deserialize_u32 => "uint32",
        deserialize_u64 => "uint64",
        deserialize_f32 => "float32",
        deserialize_f64 => "float64",
        deserialize_char => "char",
        deserialize_str => "string",
        deserialize_string => "string",
        deserialize_bytes => "uint8[]",
        deserialize_byte_buf => "uint8[]",
    }

    fn deserialize_any<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, SampleError> {
        (&mut *self.sampler).deserialize_any(visitor)
    }

    fn deserialize_option<V: Visitor<'de>>(self, _visitor: V) -> Result<V::Value, SampleError> {
        Err(SampleError::Unsupported { reason: "optional fields have no ROS 2 equivalent".into() })
    }

    fn deserialize_unit<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, SampleError> {
        (&mut *self.sampler).deserialize_unit(visitor)
    }

    fn deserialize_unit_struct<V: Visitor<'de>>(self, name: &'static str, visitor: V) -> Result<V::Value, SampleError> {
        self.shape.push_str("struct");
        (&mut *self.sampler).deserialize_unit_struct(name, visitor)
    }

    fn deserialize_newtype_struct<V: Visitor<'de>>(self, _name: &'static str, visitor: V) -> Result<V::Value, SampleError> {
        visitor.visit_newtype_struct(self)
    }

    fn deserialize_seq<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, SampleError> {
        self.array(SEQUENCE_LEN, "[]", visitor)
    }

    fn deserialize_tuple<V: Visitor<'de>>(self, len: usize, visitor: V) -> Result<V::Value, SampleError> {
        self.array(len, &format!("[{len}]"), visitor)
    }

    fn deserialize_tuple_struct<V: Visitor<'de>>(
        self,
        _name: &'static str,
        len: usize,
        visitor: V,
    ) -> Result<V::Value, SampleError> {
        self.array(len, &format!("[{len}]"), visitor)
    }

    fn deserialize_map<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, SampleError> {
        (&mut *self.sampler).deserialize_map(visitor)
    }

    fn deserialize_struct<V: Visitor<'de>>(
        self,
        name: &'static str,
        fields: &'static [&'static str],
        visitor: V,
    ) -> Result<V::Value, SampleError> {
        self.shape.push_str("struct");
        (&mut *self.sampler).deserialize_struct(name, fields, visitor)
    }

    fn deserialize_enum<V: Visitor<'de>>(
        self,
        name: &'static str,
        variants: &'static [&'static str],
        visitor: V,
    ) -> Result<V::Value, SampleError> {
        (&mut *self.sampler).deserialize_enum(name, variants, visitor)
    }

    fn deserialize_identifier<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, SampleError> {
        (&mut *self.sampler).deserialize_identifier(visitor)
    }

    fn deserialize_ignored_any<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, SampleError> {
        (&mut *self.sampler).deserialize_ignored_any(visitor)
    }
}

impl Probe<'_, '_> {
    /// Probes the first element's shape, then appends the array suffix.
    fn array<'de, V: Visitor<'de>>(&mut self, len: usize, suffix: &str, visitor: V) -> Result<V::Value, SampleError> {
        let mut element = String::new();
        let value = visitor.visit_seq(ProbedElements { sampler: self.sampler, element: &mut element, remaining: len })?;
        self.shape.push_str(&element);
        self.shape.push_str(suffix);
        Ok(value)
    }
}

/// Hands out array elements, probing the shape of the first.
struct ProbedElements<'a, 'b> {
    sampler: &'a mut Sampler,
    element: &'b mut String,
    remaining: usize,
}

impl<'de> SeqAccess<'de> for ProbedElements<'_, '_> {
    type Error = SampleError;

    fn next_element_seed<S: DeserializeSeed<'de>>(&mut self, seed: S) -> Result<Option<S::Value>, SampleError> {
        if self.remaining == 0 {
            return Ok(None);
        }
        self.remaining -= 1;
        if self.element.is_empty() {
            seed.deserialize(&mut Probe { sampler: self.sampler, shape: self.element }).map(Some)
        } else {
            seed.deserialize(&mut *self.sampler).map(Some)
        }
    }
}
