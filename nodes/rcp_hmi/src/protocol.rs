//! The WebSocket's messages between the page and the HMI node, as JSON text frames (camera pictures travel as
//! binary frames, see [`encode_frame`]). Strict on input: an unknown message or field is refused with an
//! `error` message to the page, never a dropped socket.

use serde::{Deserialize, Serialize};

/// What the page sends.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum ClientMsg {
    /// Open an RCP session: TCP to `addr`, then `CONNECT <profile> [<secret>]`, then `CONTROL BEGIN` if `control`.
    /// The session is re-opened the same way after a lost connection until the page disconnects.
    Connect {
        addr: String,
        profile: String,
        #[serde(default)]
        secret: Option<String>,
        #[serde(default)]
        control: bool,
    },
    /// `DISCONNECT`, then close, and stop reconnecting.
    Disconnect,
    /// One RCP line to send as it is.
    Line { text: String },
}

/// Phases of the RCP connection, as the page shows them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum LinkPhase {
    Disconnected,
    Connecting,
    Connected,
    /// Lost; the next attempt is scheduled.
    Reconnecting,
}

/// What the HMI node sends the page.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum ServerMsg {
    /// First message on every socket. `gateways` are the addresses a `connect` may name, the default first;
    /// `secret_held`: the HMI sends its own operator secret when the page gives none.
    Hello {
        node: String,
        default_addr: String,
        direct_addr: String,
        gateways: Vec<GatewayChoice>,
        secret_held: bool,
        ground_domain: Option<u16>,
    },
    /// The RCP connection's state. `commands` numbers the command lists: command indices are per list, and a new
    /// list starts with each new gateway session (a resumed session keeps its list).
    Link { phase: LinkPhase, addr: String, detail: String, attempt: u32, commands: u32 },
    /// A line on the RCP connection: `dir` is `out` (to the robot) or `in` (from it). `index` is the sent line's
    /// position for `out` lines.
    Rcp { dir: &'static str, text: String, index: Option<usize>, t_ms: u64 },
    /// A command's state changed. `state` is one of SENT, QUEUED, STARTED, CHOOSING, COMPLETED, KO,
    /// INTERRUPTED, LOST (the connection ended before its final reply).
    Cmd { index: usize, id: Option<u64>, text: String, state: String, detail: String, choices: Vec<String> },
    /// A request the page made could not be carried out.
    Error { text: String },
}

/// One gateway address the page may connect to, and what it is (`delayed`: through the link, `direct`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GatewayChoice {
    pub name: &'static str,
    pub addr: String,
}

/// Kind byte of a camera picture in a binary WebSocket frame.
pub const FRAME_JPEG: u8 = 1;

/// A binary frame: kind, the picture's stamp (ns, the simulator's clock), when the HMI node received it (ns, its
/// wall clock), then the JPEG bytes. The page subtracts the stamp from its own clock for the frame latency.
pub fn encode_frame(stamp_ns: i64, received_ns: i64, jpeg: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(17 + jpeg.len());
    out.push(FRAME_JPEG);
    out.extend_from_slice(&stamp_ns.to_le_bytes());
    out.extend_from_slice(&received_ns.to_le_bytes());
    out.extend_from_slice(jpeg);
    out
}

/// Reads a page message; the error text says what was wrong.
pub fn parse_client(text: &str) -> Result<ClientMsg, String> {
    serde_json::from_str(text).map_err(|e| format!("bad message: {e}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn page_messages_parse_strictly() {
        assert_eq!(
            parse_client(r#"{"type":"connect","addr":"127.0.0.1:4748","profile":"operator","secret":"hoap3","control":true}"#),
            Ok(ClientMsg::Connect { addr: "127.0.0.1:4748".into(), profile: "operator".into(), secret: Some("hoap3".into()), control: true })
        );
        assert_eq!(parse_client(r#"{"type":"line","text":"QUERY POSITION"}"#), Ok(ClientMsg::Line { text: "QUERY POSITION".into() }));
        assert_eq!(parse_client(r#"{"type":"disconnect"}"#), Ok(ClientMsg::Disconnect));
        assert!(parse_client(r#"{"type":"line","text":"x","extra":1}"#).is_err());
        assert!(parse_client(r#"{"type":"fly"}"#).is_err());
        assert!(parse_client("not json").is_err());
    }

    #[test]
    fn server_messages_are_tagged_json_and_frames_carry_their_stamps() {
        let m = ServerMsg::Link { phase: LinkPhase::Reconnecting, addr: "a".into(), detail: "refused".into(), attempt: 2, commands: 3 };
        assert_eq!(serde_json::to_string(&m).expect("json"), r#"{"type":"link","phase":"reconnecting","addr":"a","detail":"refused","attempt":2,"commands":3}"#);
        let f = encode_frame(-2, 7, &[0xff, 0xd8]);
        assert_eq!(f.len(), 19);
        assert_eq!(f[0], FRAME_JPEG);
        assert_eq!(i64::from_le_bytes(f[1..9].try_into().expect("8 bytes")), -2);
        assert_eq!(i64::from_le_bytes(f[9..17].try_into().expect("8 bytes")), 7);
        assert_eq!(&f[17..], &[0xff, 0xd8]);
    }
}
