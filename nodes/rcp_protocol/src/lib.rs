//! Robot Command Protocol (RCP): sans-IO parser of operator lines and encoder of replies, strategy requests and notifications.
//!
//! Nothing here touches a socket or a clock: [`LineFramer`] turns bytes into lines, [`parse_line`] turns a line
//! into a [`Command`] or a [`ParseError`] (which maps to a [`KoCode`]), and the types of [`encode`] print every
//! line the robot side sends. [`decode`] reads those lines back, for clients and tests. [`redact`] hides the
//! secret of a CONNECT line wherever a line is written down. [`tag`] splits the optional client tag (` #<tag>`)
//! off a line. [`grammar::FORMS`] is the grammar as data (every
//! command form with a one-line description), for clients' help and completion; the parser's tests check it.
//! The grammar is documented in `docs/rcp-protocol.md` at the root of the repository.

pub mod code;
pub mod command;
pub mod decode;
pub mod encode;
pub mod framer;
pub mod grammar;
pub mod parse;
pub mod redact;
pub mod tag;

pub use code::KoCode;
pub use command::{
    BodyPart, Command, CommandId, DropTarget, Guard, HeadDirection, Motion, NotificationKind, NotificationSet, ObjectId, StartTime,
    TurnDirection,
    WalkDirection,
};
pub use decode::{decode_server_line, DecodeError, ServerLine};
pub use encode::{Greeting, Notification, Refusal, Reply, ReplyBody, SelectStrategy};
pub use framer::{FrameEvent, LineFramer};
pub use parse::{parse_line, parse_str, parse_tagged_line, ParseError};
pub use redact::redact;
pub use tag::{split_reply_suffixes, split_reply_tag, split_tag, BadTag, ClientTag, ReplySuffixes};

/// The longest line content (without its LF or CRLF) either side may send, in bytes.
pub const MAX_LINE_BYTES: usize = 1024;

/// The protocol version announced in the greeting.
pub const PROTOCOL_VERSION: &str = "1.0";
