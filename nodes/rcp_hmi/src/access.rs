//! Who may use the HMI, sans-IO: the run's access token (its cookie, its `Authorization: Bearer` header, its
//! `?token=` link), the origins whose pages may open the WebSocket, and the security headers of every answer.
//!
//! Rules:
//! 1. Every request needs the token, by the cookie the first load with `?token=` sets, or by the header. The
//!    comparison takes the same time wherever the first differing byte is.
//! 2. The WebSocket upgrade needs an `Origin` that is the HMI's own (what it listens on; on loopback both
//!    `127.0.0.1` and `localhost`) or a configured one; no `Origin` is refused too, so a page of another site
//!    cannot drive the robot through the operator's browser.
//! 3. The page may not be framed, and may load and connect only to its own origin (the CSP).

use std::net::{IpAddr, SocketAddr};

/// Longest and shortest token accepted from the environment or a file.
const TOKEN_MIN: usize = 16;
const TOKEN_MAX: usize = 256;
/// Random bytes in a generated token (hex-encoded: twice as many characters).
const TOKEN_BYTES: usize = 24;

/// Why a token was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum TokenError {
    #[error("the access token must have {TOKEN_MIN} to {TOKEN_MAX} characters, it has {len}")]
    Length { len: usize },
    #[error("the access token may hold only letters, digits and - . _ ~ (it goes into a URL and a cookie)")]
    Characters,
}

/// The run's access token. Its `Debug` does not show it.
#[derive(Clone, PartialEq, Eq)]
pub struct Token(String);

impl std::fmt::Debug for Token {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Token(***)")
    }
}

impl Token {
    /// A fresh token from the operating system's random source (through rand's CSPRNG).
    pub fn random() -> Self {
        use rand::RngCore as _;
        let mut bytes = [0u8; TOKEN_BYTES];
        rand::rng().fill_bytes(&mut bytes);
        Self(bytes.iter().map(|b| format!("{b:02x}")).collect())
    }

    /// A token given by the operator (surrounding white space, e.g. a file's last newline, is dropped).
    pub fn parse(text: &str) -> Result<Self, TokenError> {
        let t = text.trim();
        if !(TOKEN_MIN..=TOKEN_MAX).contains(&t.len()) {
            return Err(TokenError::Length { len: t.len() });
        }
        if !t.bytes().all(|b| b.is_ascii_alphanumeric() || b"-._~".contains(&b)) {
            return Err(TokenError::Characters);
        }
        Ok(Self(t.to_owned()))
    }

    pub fn as_str(&self) -> &str {
        &self.0
    }

    /// Whether `candidate` is this token, in time that does not depend on where they differ.
    pub fn matches(&self, candidate: &str) -> bool {
        constant_time_eq(self.0.as_bytes(), candidate.as_bytes())
    }
}

/// Equality that reads every byte; only the length (public: every token of a run has the same) returns early.
fn constant_time_eq(a: &[u8], b: &[u8]) -> bool {
    if a.len() != b.len() {
        return false;
    }
    let diff = a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y));
    std::hint::black_box(diff) == 0
}

/// The cookie's name: cookies are shared by every port of a host, so two HMIs on one machine each get their own.
pub fn cookie_name(port: u16) -> String {
    format!("rcp_hmi_token_{port}")
}

/// The `Set-Cookie` value that carries the token for later requests: never readable by the page's scripts, never
/// sent with a request another site starts.
pub fn set_cookie(port: u16, token: &Token) -> String {
    format!("{}={}; Path=/; HttpOnly; SameSite=Strict", cookie_name(port), token.as_str())
}

/// What a request presented.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Presented {
    /// The right token, by cookie or header.
    Valid,
    /// The right token in the URL's query: answer with the cookie and send the browser to the same path
    /// without it, so the token leaves the address bar and the history.
    ValidInQuery,
    /// None, or a wrong one.
    Missing,
}

/// Checks the token of one request: `cookies` are its `Cookie` header values, `authorization` its
/// `Authorization` header, `query` its URL's query string.
pub fn check_request<'a>(
    token: &Token,
    port: u16,
    cookies: impl IntoIterator<Item = &'a str>,
    authorization: Option<&str>,
    query: Option<&str>,
) -> Presented {
    let name = cookie_name(port);
    let by_cookie = cookies
        .into_iter()
        .flat_map(|h| h.split(';'))
        .filter_map(|c| c.trim().split_once('='))
        .any(|(n, v)| n == name && token.matches(v));
    let by_header = authorization.and_then(|a| a.strip_prefix("Bearer ")).is_some_and(|v| token.matches(v.trim()));
    if by_cookie || by_header {
        return Presented::Valid;
    }
    let by_query = query.is_some_and(|q| q.split('&').filter_map(|kv| kv.strip_prefix("token=")).any(|v| token.matches(v)));
    if by_query {
        Presented::ValidInQuery
    } else {
        Presented::Missing
    }
}

/// The URL the operator opens: the listen address, with `127.0.0.1` for an unspecified one.
pub fn page_url(listen: SocketAddr, token: &Token) -> String {
    let host = match listen.ip() {
        IpAddr::V4(ip) if ip.is_unspecified() => "127.0.0.1".to_owned(),
        IpAddr::V6(ip) if ip.is_unspecified() => "[::1]".to_owned(),
        IpAddr::V4(ip) => ip.to_string(),
        IpAddr::V6(ip) => format!("[{ip}]"),
    };
    format!("http://{host}:{}/?token={}", listen.port(), token.as_str())
}

/// `scheme://host[:port]` in lower case, or why `origin` is not one.
pub fn normalise_origin(origin: &str) -> Result<String, String> {
    let o = origin.trim().trim_end_matches('/').to_ascii_lowercase();
    let Some((scheme, rest)) = o.split_once("://") else {
        return Err(format!("{origin:?} is not an origin like https://hmi.example.org"));
    };
    if !matches!(scheme, "http" | "https") || rest.is_empty() || rest.contains(['/', '?', '#', '@', ' ']) {
        return Err(format!("{origin:?} is not an origin like https://hmi.example.org (http or https, no path)"));
    }
    Ok(o)
}

/// The origins whose pages may open the WebSocket.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Origins {
    allowed: Vec<String>,
}

impl Origins {
    /// The HMI's own origins for `listen`, and `extra` (already checked by the config).
    pub fn new(listen: SocketAddr, extra: &[String]) -> Self {
        let port = listen.port();
        let with_port = |host: &str| if port == 80 { format!("http://{host}") } else { format!("http://{host}:{port}") };
        let mut allowed = vec![];
        match listen.ip() {
            ip if ip.is_loopback() || ip.is_unspecified() => {
                allowed.push(with_port("127.0.0.1"));
                allowed.push(with_port("localhost"));
                if ip.is_ipv6() {
                    allowed.push(with_port("[::1]"));
                }
            }
            IpAddr::V4(ip) => allowed.push(with_port(&ip.to_string())),
            IpAddr::V6(ip) => allowed.push(with_port(&format!("[{ip}]"))),
        }
        allowed.extend(extra.iter().filter_map(|o| normalise_origin(o).ok()));
        allowed.dedup();
        Self { allowed }
    }

    /// Whether a page of `origin` (the request's `Origin` header; `None`: none sent) may open the WebSocket.
    pub fn allows(&self, origin: Option<&str>) -> bool {
        origin.and_then(|o| normalise_origin(o).ok()).is_some_and(|o| self.allowed.contains(&o))
    }

    pub fn list(&self) -> &[String] {
        &self.allowed
    }

    /// The page's Content-Security-Policy: everything from its own origin, camera pictures as blob URLs, the
    /// WebSocket to the allowed origins (spelled out: older browsers do not count ws: as 'self'), no framing.
    pub fn content_security_policy(&self) -> String {
        let ws: Vec<String> = self
            .allowed
            .iter()
            .map(|o| o.replacen("https://", "wss://", 1).replacen("http://", "ws://", 1))
            .collect();
        format!(
            "default-src 'self'; script-src 'self'; style-src 'self'; img-src 'self' blob: data:; connect-src 'self' {}; \
             base-uri 'none'; form-action 'self'; object-src 'none'; frame-ancestors 'none'",
            ws.join(" ")
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn token() -> Token {
        Token::parse("0123456789abcdef-token").expect("token")
    }

    #[test]
    fn random_tokens_differ_and_are_valid_tokens() {
        let (a, b) = (Token::random(), Token::random());
        assert_ne!(a, b);
        assert_eq!(a.as_str().len(), 2 * TOKEN_BYTES);
        assert_eq!(Token::parse(a.as_str()), Ok(a.clone()));
        assert_eq!(format!("{a:?}"), "Token(***)");
    }

    #[test]
    fn operator_tokens_are_checked() {
        assert_eq!(Token::parse("  0123456789abcdef\n").map(|t| t.as_str().to_owned()), Ok("0123456789abcdef".into()));
        assert_eq!(Token::parse("short"), Err(TokenError::Length { len: 5 }));
        assert_eq!(Token::parse("0123456789abcdef;x=1"), Err(TokenError::Characters));
    }

    #[test]
    fn the_token_comes_by_cookie_header_or_query() {
        let t = token();
        let ok = "0123456789abcdef-token";
        assert_eq!(check_request(&t, 8047, [format!("a=b; rcp_hmi_token_8047={ok}").as_str()], None, None), Presented::Valid);
        // Another HMI's cookie on the same host is not this one's.
        assert_eq!(check_request(&t, 8047, [format!("rcp_hmi_token_8048={ok}").as_str()], None, None), Presented::Missing);
        assert_eq!(check_request(&t, 8047, [], Some(&format!("Bearer {ok}")), None), Presented::Valid);
        assert_eq!(check_request(&t, 8047, [], Some(&format!("Basic {ok}")), None), Presented::Missing);
        assert_eq!(check_request(&t, 8047, [], None, Some(&format!("x=1&token={ok}"))), Presented::ValidInQuery);
        assert_eq!(check_request(&t, 8047, ["rcp_hmi_token_8047=0123456789abcdef-tokeN"], None, Some("token=nope")), Presented::Missing);
        assert_eq!(check_request(&t, 8047, [], None, None), Presented::Missing);
        assert!(set_cookie(8047, &t).contains("HttpOnly") && set_cookie(8047, &t).contains("SameSite=Strict"));
    }

    #[test]
    fn constant_time_equality_is_equality() {
        assert!(constant_time_eq(b"abc", b"abc"));
        assert!(!constant_time_eq(b"abc", b"abd"));
        assert!(!constant_time_eq(b"abc", b"abcd"));
        assert!(constant_time_eq(b"", b""));
    }

    #[test]
    fn only_own_and_configured_origins_may_open_the_websocket() {
        let o = Origins::new("127.0.0.1:8047".parse().expect("addr"), &["https://HMI.example.org/".into()]);
        assert!(o.allows(Some("http://127.0.0.1:8047")));
        assert!(o.allows(Some("http://localhost:8047")));
        assert!(o.allows(Some("https://hmi.example.org")));
        assert!(!o.allows(Some("http://127.0.0.1:8048")));
        assert!(!o.allows(Some("https://evil.example")));
        assert!(!o.allows(Some("null")));
        assert!(!o.allows(None));
        let lan = Origins::new("192.168.1.5:8047".parse().expect("addr"), &[]);
        assert_eq!(lan.list(), ["http://192.168.1.5:8047"]);
        let v6 = Origins::new("[::1]:80".parse().expect("addr"), &[]);
        assert_eq!(v6.list(), ["http://127.0.0.1", "http://localhost", "http://[::1]"]);
    }

    #[test]
    fn the_policy_forbids_framing_and_foreign_connections() {
        let csp = Origins::new("127.0.0.1:8047".parse().expect("addr"), &["https://hmi.example.org".into()]).content_security_policy();
        assert!(csp.starts_with("default-src 'self';"), "{csp}");
        assert!(csp.contains("connect-src 'self' ws://127.0.0.1:8047 ws://localhost:8047 wss://hmi.example.org;"), "{csp}");
        assert!(csp.ends_with("frame-ancestors 'none'"), "{csp}");
    }

    #[test]
    fn the_logged_url_is_one_to_open() {
        let t = token();
        assert_eq!(page_url("127.0.0.1:8047".parse().expect("addr"), &t), "http://127.0.0.1:8047/?token=0123456789abcdef-token");
        assert_eq!(page_url("0.0.0.0:8047".parse().expect("addr"), &t), "http://127.0.0.1:8047/?token=0123456789abcdef-token");
    }
}
