//! CDR encoding of messages as ROS 2 puts them on the wire and in bags: a 4-byte encapsulation
//! header (`00 01 00 00`, plain CDR little endian) followed by the CDR body.

use byteorder::{BigEndian, LittleEndian};
use serde::{de::DeserializeOwned, Serialize};

/// Encapsulation header of plain CDR, little endian (what ROS 2 peers send on x86 and ARM).
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];
/// Encapsulation header of plain CDR, big endian.
pub const CDR_BE_HEADER: [u8; 4] = [0x00, 0x00, 0x00, 0x00];

#[derive(Debug, thiserror::Error)]
pub enum CdrError {
    #[error("CDR data of {len} bytes is shorter than its 4-byte encapsulation header")]
    TooShort { len: usize },
    #[error("encapsulation {id:02x?} is not plain CDR (00 00 big endian or 00 01 little endian)")]
    UnsupportedEncapsulation { id: [u8; 2] },
    #[error("cannot encode as CDR")]
    Encode {
        #[source]
        source: cdr_encoding::Error,
    },
    #[error("cannot decode CDR body")]
    Decode {
        #[source]
        source: cdr_encoding::Error,
    },
}

/// Encodes a message with its encapsulation header, little endian.
pub fn to_bytes<T: Serialize>(message: &T) -> Result<Vec<u8>, CdrError> {
    let mut out = CDR_LE_HEADER.to_vec();
    out.extend(to_body(message)?);
    Ok(out)
}

/// Decodes a message with its encapsulation header, either byte order. Bytes after the message
/// (alignment padding some writers add) are ignored.
pub fn from_bytes<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, CdrError> {
    let (header, body) = bytes.split_at_checked(4).ok_or(CdrError::TooShort { len: bytes.len() })?;
    let result = match [header[0], header[1]] {
        [0x00, 0x01] => cdr_encoding::from_bytes::<T, LittleEndian>(body),
        [0x00, 0x00] => cdr_encoding::from_bytes::<T, BigEndian>(body),
        id => return Err(CdrError::UnsupportedEncapsulation { id }),
    };
    result.map(|(message, _consumed)| message).map_err(|source| CdrError::Decode { source })
}

/// Encodes the CDR body only (little endian, no header), as RustDDS hands it to serde.
pub fn to_body<T: Serialize>(message: &T) -> Result<Vec<u8>, CdrError> {
    cdr_encoding::to_vec::<T, LittleEndian>(message).map_err(|source| CdrError::Encode { source })
}

/// Decodes a little-endian CDR body without header.
pub fn from_body<T: DeserializeOwned>(body: &[u8]) -> Result<T, CdrError> {
    cdr_encoding::from_bytes::<T, LittleEndian>(body)
        .map(|(message, _consumed)| message)
        .map_err(|source| CdrError::Decode { source })
}
