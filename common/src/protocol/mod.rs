//! The wire protocol between the world and its agents (postcard over zenoh).
//!
//! One type per direction ([`world_to_agent`], [`agent_to_world`]) plus the join handshake
//! ([`join`]), and the key expressions they travel on ([`keys`]). [`report`] is the third
//! channel: the JSON lines a world prints for the process that started it (`--progress`). Every message is wrapped
//! in an [`Envelope`] that carries [`PROTOCOL_VERSION`]: a peer that speaks another version
//! is refused at join time and its data messages are dropped with a reason.
//!
//! The encoding is pinned by golden-bytes tests: changing a message's layout changes those
//! bytes, and that must come with a new [`PROTOCOL_VERSION`].

pub mod agent_to_world;
pub mod join;
pub mod keys;
pub mod limits;
pub mod report;
pub mod world_to_agent;

use serde::{de::DeserializeOwned, Deserialize, Serialize};

use crate::summary::Reject;

pub use agent_to_world::{AgentToWorld, Command};
pub use join::{AgentConfig, Hello, JoinReply};
pub use world_to_agent::{Neighbour, Observation, RunEnd, WorldToAgent};

/// Version of the wire protocol. Bump it with every change of a message's encoding.
pub const PROTOCOL_VERSION: u16 = 10;

/// The largest message either side accepts [bytes]. An observation of a UAV that senses
/// the whole default sphere (≈ 120 cells) and a dozen neighbours is about 1 KiB.
pub const MAX_MESSAGE_BYTES: usize = 256 * 1024;

/// Every message on the wire: the protocol version first, then the body.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Envelope<T> {
    pub version: u16,
    pub body: T,
}

/// Why bytes received from the bus were not accepted as a message.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DecodeError {
    #[error("message of {len} bytes exceeds the {max}-byte limit")]
    Oversized { len: usize, max: usize },
    #[error(
        "peer speaks protocol version {got}, this build speaks {expected}: run binaries built from the same release"
    )]
    Version { got: u16, expected: u16 },
    #[error("message ends early: a truncated message")]
    Truncated,
    #[error("bytes do not decode as a message: {0}")]
    Malformed(String),
    #[error("{0} trailing bytes after the message")]
    Trailing(usize),
}

impl DecodeError {
    /// The reason counted in the run summary.
    pub fn reason(&self) -> Reject {
        match self {
            DecodeError::Oversized { .. } => Reject::Oversized,
            DecodeError::Version { .. } => Reject::Version,
            DecodeError::Truncated => Reject::Truncated,
            DecodeError::Malformed(_) => Reject::Malformed,
            DecodeError::Trailing(_) => Reject::Trailing,
        }
    }
}

/// Encodes `body` in an envelope of the current version.
pub fn encode<T: Serialize>(body: &T) -> Vec<u8> {
    postcard::to_stdvec(&Envelope { version: PROTOCOL_VERSION, body }).expect("protocol messages always serialise")
}

/// Encodes `body` as [`encode`] does, into `buffer` (cleared first): a caller that encodes
/// message after message reuses one allocation.
pub fn encode_into<T: Serialize>(body: &T, buffer: &mut Vec<u8>) {
    buffer.clear();
    let bytes = postcard::to_extend(&Envelope { version: PROTOCOL_VERSION, body }, std::mem::take(buffer));
    *buffer = bytes.expect("protocol messages always serialise");
}

/// Encodes `body` in an envelope that claims `version`: how a test plays a peer from
/// another release.
pub fn encode_as<T: Serialize>(version: u16, body: &T) -> Vec<u8> {
    postcard::to_stdvec(&Envelope { version, body }).expect("protocol messages always serialise")
}

/// Decodes an envelope of the current version, refusing oversized, foreign-version,
/// malformed or over-long input.
pub fn decode<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, DecodeError> {
    if bytes.len() > MAX_MESSAGE_BYTES {
        return Err(DecodeError::Oversized { len: bytes.len(), max: MAX_MESSAGE_BYTES });
    }
    let (version, rest): (u16, &[u8]) = postcard::take_from_bytes(bytes).map_err(malformed)?;
    if version != PROTOCOL_VERSION {
        return Err(DecodeError::Version { got: version, expected: PROTOCOL_VERSION });
    }
    let (body, rest) = postcard::take_from_bytes(rest).map_err(malformed)?;
    if !rest.is_empty() {
        return Err(DecodeError::Trailing(rest.len()));
    }
    Ok(body)
}

fn malformed(e: postcard::Error) -> DecodeError {
    match e {
        postcard::Error::DeserializeUnexpectedEnd => DecodeError::Truncated,
        e => DecodeError::Malformed(e.to_string()),
    }
}

#[cfg(test)]
pub(crate) mod golden {
    /// Formats bytes as lowercase hex for golden comparisons that read well in a diff.
    pub fn hex(bytes: &[u8]) -> String {
        bytes.iter().map(|b| format!("{b:02x}")).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn envelope_starts_with_the_version() {
        let bytes = encode(&7u32);
        assert_eq!(bytes, vec![PROTOCOL_VERSION as u8, 7]);
        assert_eq!(decode::<u32>(&bytes), Ok(7));
    }

    #[test]
    fn encoding_into_a_used_buffer_gives_the_same_bytes() {
        let mut buffer = encode(&(1u64 << 40, "a longer message than the next"));
        encode_into(&300u32, &mut buffer);
        assert_eq!(buffer, encode(&300u32));
    }

    #[test]
    fn decode_refuses_foreign_versions_truncation_trailing_and_oversize() {
        let mut bytes = encode(&300u32);
        bytes[0] = 11;
        assert_eq!(decode::<u32>(&bytes), Err(DecodeError::Version { got: 11, expected: PROTOCOL_VERSION }));
        let bytes = encode(&300u32);
        assert_eq!(decode::<u32>(&bytes[..2]), Err(DecodeError::Truncated));
        assert!(matches!(decode::<bool>(&encode(&7u8)), Err(DecodeError::Malformed(_))));
        let mut long = bytes.clone();
        long.push(0);
        assert_eq!(decode::<u32>(&long), Err(DecodeError::Trailing(1)));
        let huge = vec![0u8; MAX_MESSAGE_BYTES + 1];
        assert!(matches!(decode::<u32>(&huge), Err(DecodeError::Oversized { .. })));
        let msg = DecodeError::Version { got: 9, expected: 1 }.to_string();
        assert!(msg.contains("protocol version 9"), "{msg}");
    }
}
