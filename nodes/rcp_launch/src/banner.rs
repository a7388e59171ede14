//! The one message an operator needs from the launcher, sans-IO: once every node is up, where to connect (the
//! gateway's own port, the delayed port, the HMI's URL with its token), where the profiles' secrets are set,
//! where the bag goes, and how to stop.
//!
//! The addresses are the ones the nodes say they listen on, read from their own start-up lines, not the ones
//! the scenario asks for: a port taken, an `--listen` override or a random HMI token all show as they are.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;

/// What a node's start-up line tells about where to reach it.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
pub enum Endpoint {
    /// The gateway's own RCP port.
    Direct,
    /// The gateway's RCP over TLS port, when it serves one.
    DirectTls,
    /// The relay's RCP port: the gateway seen through the link's delay.
    Delayed,
    /// The HMI's URL, token included.
    Hmi,
    /// The folder of this run's bag.
    Bags,
}

/// The node whose line announces each endpoint, and how the line reads: the text before the value, and the text
/// that ends it (a blank when empty); and whether the banner waits for it (the TLS port is there only when the
/// gateway has a certificate, and is announced on the same line as the plain one).
const ANNOUNCED: [(Endpoint, &str, &str, &str, bool); 5] = [
    (Endpoint::Direct, "rcp_gateway", "RCP gateway listening addr=", "", true),
    (Endpoint::DirectTls, "rcp_gateway", "RCP gateway listening addr=", " tls=", false),
    (Endpoint::Delayed, "delay_relay", "delayed RCP port listening addr=Some(", ")", true),
    (Endpoint::Hmi, "rcp_hmi", "open http", "", true),
    (Endpoint::Bags, "recorder", "recording dir=", "", true),
];

/// The endpoints `line` of node `name` announces, and their values.
pub fn parse(name: &str, line: &str) -> Vec<(Endpoint, String)> {
    ANNOUNCED
        .iter()
        .filter(|(_, node, ..)| *node == name)
        .filter_map(|(what, _, before, end, _)| {
            let at = line.find(before)? + before.len();
            let rest = &line[at..];
            let value = match (what, *end) {
                // The TLS address is a field after the plain one on the gateway's line.
                (Endpoint::DirectTls, field) => rest[rest.find(field)? + field.len()..].split_whitespace().next()?,
                (_, "") => rest.split_whitespace().next()?,
                (_, end) => &rest[..rest.find(end)?],
            };
            // The HMI's marker keeps the scheme it cut off.
            let value = if *what == Endpoint::Hmi { format!("http{value}") } else { value.to_owned() };
            Some((what.clone(), value))
        })
        .collect()
}

/// Which nodes are up and what they announced, until the banner is due; then what changed.
#[derive(Debug, Clone)]
pub struct Banner {
    waiting: BTreeSet<String>,
    expected: BTreeSet<Endpoint>,
    seen: BTreeMap<Endpoint, String>,
    printed: bool,
    rcp: String,
    gateway_config: String,
}

impl Banner {
    /// For the nodes `names` the launcher runs; `rcp` is how to run the terminal client, `gateway_config` where the
    /// profiles and secrets are set.
    pub fn new(names: &[String], rcp: String, gateway_config: String) -> Self {
        let expected = ANNOUNCED
            .iter()
            .filter(|(_, node, .., required)| *required && names.iter().any(|n| n == node))
            .map(|(e, ..)| e.clone())
            .collect();
        Self { waiting: names.iter().cloned().collect(), expected, seen: BTreeMap::new(), printed: false, rcp, gateway_config }
    }

    /// Node `name` said it is up. The banner, when this was the last thing it waited for.
    pub fn up(&mut self, name: &str) -> Option<String> {
        self.waiting.remove(name);
        self.due()
    }

    /// Node `name` wrote `line`. The banner when it is now due; after it, one line when an address changed (a
    /// restarted HMI's new token, say).
    pub fn line(&mut self, name: &str, line: &str) -> Option<String> {
        let mut changed = Vec::new();
        for (what, value) in parse(name, line) {
            let before = self.seen.insert(what.clone(), value.clone());
            if before.as_deref() != Some(value.as_str()) {
                changed.push(format!("{} {value}", label(&what)));
            }
        }
        if !self.printed {
            return self.due();
        }
        (!changed.is_empty()).then(|| format!("{name} restarted: {}", changed.join(", ")))
    }

    fn due(&mut self) -> Option<String> {
        let ready = !self.printed && self.waiting.is_empty() && self.expected.iter().all(|e| self.seen.contains_key(e));
        ready.then(|| {
            self.printed = true;
            self.text()
        })
    }

    fn text(&self) -> String {
        let mut s = String::from("\n============================================================================\n");
        s.push_str(" Every node is up.\n");
        let rcp = &self.rcp;
        for (what, value) in &self.seen {
            let _ = match what {
                Endpoint::Direct => writeln!(s, "   RCP console, gateway's own port:  {rcp} {value}"),
                Endpoint::DirectTls => writeln!(s, "   RCP over TLS, gateway's own port: {rcp} --tls --ca <CA file> {value}"),
                Endpoint::Delayed => writeln!(s, "   RCP console, through the link:    {rcp} {value}"),
                Endpoint::Hmi => writeln!(s, "   HMI: open {value}"),
                Endpoint::Bags => writeln!(s, "   This session's bag: {value}"),
            };
        }
        if self.seen.contains_key(&Endpoint::Direct) {
            let _ = writeln!(
                s,
                "   Profiles and their secrets: {} (or RCP_GATEWAY_SECRET_<PROFILE>);\n   an operator types `CONNECT operator <secret>`, then `CONTROL BEGIN`.",
                self.gateway_config
            );
        }
        s.push_str("   Ctrl-C stops everything.\n");
        s.push_str("============================================================================");
        s
    }
}

fn label(what: &Endpoint) -> &'static str {
    match what {
        Endpoint::Direct => "the gateway listens on",
        Endpoint::DirectTls => "its TLS port is",
        Endpoint::Delayed => "the delayed port is",
        Endpoint::Hmi => "open",
        Endpoint::Bags => "bag",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GATEWAY: &str = "2026-12-22T07:20:31.107635Z  INFO RCP gateway listening addr=127.0.0.1:4747";
    const RELAY: &str = "2026-12-22T07:20:31.039802Z  INFO delayed RCP port listening addr=Some(127.0.0.1:4748) gateway=127.0.0.1:4747";
    const HMI: &str = "2026-12-22T07:20:31.2Z  INFO HMI serving, open http://127.0.0.1:8047/?token=abc123 listen=127.0.0.1:8047";
    const BAGS: &str = "2026-12-22T07:20:31.482447Z  INFO recording dir=/x/bags/2026-12-22T07-20-31Z";

    fn names(n: &[&str]) -> Vec<String> {
        n.iter().map(|s| (*s).to_owned()).collect()
    }

    #[test]
    fn each_endpoint_is_read_from_its_nodes_line_only() {
        assert_eq!(parse("rcp_gateway", GATEWAY), [(Endpoint::Direct, "127.0.0.1:4747".into())]);
        assert_eq!(parse("delay_relay", RELAY), [(Endpoint::Delayed, "127.0.0.1:4748".into())]);
        assert_eq!(parse("rcp_hmi", HMI), [(Endpoint::Hmi, "http://127.0.0.1:8047/?token=abc123".into())]);
        assert_eq!(parse("recorder", BAGS), [(Endpoint::Bags, "/x/bags/2026-12-22T07-20-31Z".into())]);
        // The recorder's other lines, and a line of another node that quotes the text, announce nothing.
        assert_eq!(parse("recorder", "INFO recording topic topic=/odom"), []);
        assert_eq!(parse("gait_planner", GATEWAY), []);
        assert_eq!(parse("delay_relay", "delayed RCP port listening addr=None"), []);
        // A gateway with a certificate names its TLS port on the same line.
        let tls = format!("{GATEWAY} tls=127.0.0.1:4749 client_certificates=true");
        assert_eq!(
            parse("rcp_gateway", &tls),
            [(Endpoint::Direct, "127.0.0.1:4747".into()), (Endpoint::DirectTls, "127.0.0.1:4749".into())]
        );
    }

    #[test]
    fn the_banner_comes_once_every_node_is_up_and_every_address_known() {
        let mut b = Banner::new(&names(&["joint_state_sim", "rcp_gateway", "delay_relay", "rcp_hmi"]), "target/release/rcp".into(), "config/gateway.yaml".into());
        assert_eq!(b.up("joint_state_sim"), None);
        assert_eq!(b.line("rcp_gateway", GATEWAY), None);
        assert_eq!(b.up("rcp_gateway"), None);
        assert_eq!(b.up("delay_relay"), None);
        assert_eq!(b.line("delay_relay", RELAY), None);
        // Every node up, but the HMI's URL not yet known.
        assert_eq!(b.up("rcp_hmi"), None);
        let text = b.line("rcp_hmi", HMI).expect("the banner");
        assert!(text.contains("own port:  target/release/rcp 127.0.0.1:4747\n"), "{text}");
        assert!(text.contains("the link:    target/release/rcp 127.0.0.1:4748\n"), "{text}");
        assert!(text.contains("open http://127.0.0.1:8047/?token=abc123"), "{text}");
        assert!(text.contains("config/gateway.yaml"), "{text}");
        assert!(text.contains("Ctrl-C stops everything."), "{text}");
        assert!(!text.contains("bag"), "no recorder, no bag line: {text}");
        // Once: a node up again (restarted) does not repeat it.
        assert_eq!(b.up("rcp_gateway"), None);
        assert_eq!(b.line("rcp_gateway", GATEWAY), None);
        // A restarted HMI's new token is told.
        let hmi2 = HMI.replace("abc123", "def456");
        assert_eq!(b.line("rcp_hmi", &hmi2), Some("rcp_hmi restarted: open http://127.0.0.1:8047/?token=def456".into()));
    }

    #[test]
    fn a_tls_port_is_shown_when_the_gateway_serves_one_and_never_waited_for() {
        let mut b = Banner::new(&names(&["rcp_gateway"]), "rcp".into(), "config/gateway.yaml".into());
        b.up("rcp_gateway");
        let text = b.line("rcp_gateway", &format!("{GATEWAY} tls=127.0.0.1:4749 client_certificates=true")).expect("banner");
        assert!(text.contains("RCP over TLS, gateway's own port: rcp --tls --ca <CA file> 127.0.0.1:4749\n"), "{text}");
        let mut plain = Banner::new(&names(&["rcp_gateway"]), "rcp".into(), "config/gateway.yaml".into());
        plain.up("rcp_gateway");
        assert!(!plain.line("rcp_gateway", GATEWAY).expect("banner without TLS").contains("TLS"));
    }

    #[test]
    fn without_the_gateway_there_is_no_console_or_profile_line() {
        let mut b = Banner::new(&names(&["joint_state_sim", "gait_planner"]), "target/release/rcp".into(), "config/gateway.yaml".into());
        b.up("joint_state_sim");
        let text = b.up("gait_planner").expect("the banner");
        assert!(!text.contains("rcp") && !text.contains("Profiles"), "{text}");
        assert!(text.contains("Every node is up."), "{text}");
    }
}
