//! Where the tunnel's two sides meet: one Zenoh endpoint, listened on by the loop's host
//! and connected to by the watching host, with every other way of finding peers off.
//!
//! Zenoh's defaults are made for a robot's LAN: a peer listens on every interface at a
//! random port and finds others by UDP multicast. Here a session does one thing: the
//! exporting side listens on the one endpoint given (default
//! `exo_shared::services::DEFAULT_REMOTE_ENDPOINT`, loopback), the importing side
//! connects to it (and keeps retrying until it is there), multicast and gossip scouting
//! are off, and nothing else is listened on.

use std::str::FromStr;

/// A checked Zenoh endpoint, `tcp/<ip address>:<port>`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Endpoint {
    text: String,
    loopback: bool,
}

impl Endpoint {
    /// Parses `tcp/IP:PORT`; the message names what is wrong.
    pub fn parse(text: &str) -> anyhow::Result<Self> {
        let loopback = exo_shared::services::validate_endpoint(text).map_err(anyhow::Error::msg)?;
        zenoh::config::EndPoint::from_str(text)
            .map_err(|e| anyhow::anyhow!("endpoint `{text}`: Zenoh refuses it: {e}"))?;
        Ok(Self { text: text.to_owned(), loopback })
    }

    /// As given.
    pub fn as_str(&self) -> &str {
        &self.text
    }

    /// True for a loopback address (this host only).
    pub fn is_loopback(&self) -> bool {
        self.loopback
    }
}

/// Which side of the tunnel a session is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    /// The loop's host: listens on the endpoint.
    Listen,
    /// The watching host: connects to the endpoint.
    Connect,
}

/// The Zenoh configuration of one side: a peer that listens on (or connects to) `endpoint`
/// and nothing else.
pub fn session_config(endpoint: &Endpoint, side: Side) -> anyhow::Result<zenoh::Config> {
    let mut c = zenoh::Config::default();
    let one = format!("[\"{}\"]", endpoint.as_str());
    let (listen, connect) = match side {
        Side::Listen => (one.as_str(), "[]"),
        Side::Connect => ("[]", one.as_str()),
    };
    for (key, value) in [
        ("mode", "\"peer\""),
        ("listen/endpoints", listen),
        ("connect/endpoints", connect),
        ("scouting/multicast/enabled", "false"),
        ("scouting/gossip/enabled", "false"),
        ("adminspace/enabled", "false"),
    ] {
        c.insert_json5(key, value).map_err(|e| anyhow::anyhow!("Zenoh configuration `{key}` = {value}: {e}"))?;
    }
    Ok(c)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zenoh_accepts_what_the_project_accepts() {
        assert!(Endpoint::parse(exo_shared::services::DEFAULT_REMOTE_ENDPOINT).unwrap().is_loopback());
        assert!(!Endpoint::parse("tcp/192.0.2.7:7447").unwrap().is_loopback());
        assert!(Endpoint::parse("udp/127.0.0.1:7447").unwrap_err().to_string().contains("expected tcp/"));
    }

    #[test]
    fn a_side_listens_or_connects_on_the_one_endpoint_and_scouts_nowhere() {
        let e = Endpoint::parse("tcp/127.0.0.1:7999").unwrap();
        for (side, listen, connect) in
            [(Side::Listen, "[\"tcp/127.0.0.1:7999\"]", "[]"), (Side::Connect, "[]", "[\"tcp/127.0.0.1:7999\"]")]
        {
            let c = session_config(&e, side).unwrap();
            let get = |k: &str| c.get_json(k).unwrap().replace(' ', "");
            assert_eq!(get("listen/endpoints"), listen, "{side:?}");
            assert_eq!(get("connect/endpoints"), connect, "{side:?}");
            assert_eq!(get("scouting/multicast/enabled"), "false");
            assert_eq!(get("scouting/gossip/enabled"), "false");
            assert_eq!(get("mode"), "\"peer\"");
        }
    }
}
