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
    let mut sampler = Sampler { counter: seed.wrapping_mul(1000).wrapping_add(1) };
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

macro_rules! sample_int {
    ($($method:ident => $visit:ident($ty:ty, $modulo:expr)),* $(,)?) => {
        $(
            fn $method<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, SampleError> {
                // Small values stay valid for every width and sign; the modulo keeps them in range.
                let n = self.next() % $modulo;
                visitor.$visit(n as $ty)
            }
        )*
    };
}

impl<'de> Deserializer<'de> for &mut Sampler {
    type Error = SampleError;

    sample_int! {
        deserialize_i8 => visit_i8(i8, 127),
        deserialize_i16 => visit_i16(i16, 32_767),
        deserialize_i32 => visit_i32(i32, 2_147_483_647),
        deserialize_i64 => visit_i64(i64, u32::MAX),
        deserialize_u8 => visit_u8(u8, 255),
        deserialize_u16 => visit_u16(u16, 65_535),
        deserialize_u32 => visit_u32(u32, u32::MAX),
        deserialize_u64 => visit_u64(u64, u32::MAX),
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

/// The serde field names of a struct type, in declaration order (what the CDR layout follows).
pub fn serde_field_names<T: DeserializeOwned>() -> Result<Vec<&'static str>, SampleError> {
    struct FieldNames(Option<&'static [&'static str]>, Sampler);

    impl<'de> Deserializer<'de> for &mut FieldNames {
        type Error = SampleError;

        fn deserialize_struct<V: Visitor<'de>>(
            self,
            name: &'static str,
            fields: &'static [&'static str],
            visitor: V,
        ) -> Result<V::Value, SampleError> {
            self.0 = Some(fields);
            (&mut self.1).deserialize_struct(name, fields, visitor)
        }

        fn deserialize_any<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, SampleError> {
            (&mut self.1).deserialize_any(visitor)
        }

        serde::forward_to_deserialize_any! {
            bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string bytes byte_buf option
            unit unit_struct newtype_struct seq tuple tuple_struct map enum identifier ignored_any
        }
    }

    let mut names = FieldNames(None, Sampler { counter: 1 });
    T::deserialize(&mut names)?;
    names.0.map(<[_]>::to_vec).ok_or_else(|| SampleError::Unsupported { reason: "not a struct".into() })
}
