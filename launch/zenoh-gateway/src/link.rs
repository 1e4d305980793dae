//! The zenoh session of a gateway: peer mode, one TCP endpoint to listen on or to connect to,
//! no multicast scouting (the two gateways find each other through the endpoint only).

use anyhow::Context;
use zenoh::Wait;

/// Listen on the endpoint, or connect to it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    Listen,
    Connect,
}

/// Checks a `tcp/HOST:PORT` endpoint (IPv4, `[IPv6]` or a host name; port 1-65535).
pub fn check_endpoint(endpoint: &str) -> Result<(), String> {
    let rest = endpoint.strip_prefix("tcp/").ok_or_else(|| {
        format!("endpoint '{endpoint}' must start with tcp/ (only TCP is built in)")
    })?;
    let (host, port) = rest
        .rsplit_once(':')
        .ok_or_else(|| format!("endpoint '{endpoint}' needs HOST:PORT after tcp/"))?;
    let port: u16 = port
        .parse()
        .map_err(|_| format!("endpoint '{endpoint}': port '{port}' is not 1-65535"))?;
    if port == 0 {
        return Err(format!("endpoint '{endpoint}': port 0 is not a fixed port"));
    }
    let host = host.trim_start_matches('[').trim_end_matches(']');
    let ok = !host.is_empty()
        && (host.parse::<std::net::IpAddr>().is_ok()
            || host
                .bytes()
                .all(|b| b.is_ascii_alphanumeric() || b == b'-' || b == b'.'));
    if !ok {
        return Err(format!(
            "endpoint '{endpoint}': '{host}' is not an address or host name"
        ));
    }
    Ok(())
}

/// The session configuration (JSON5 keys of zenoh's config file).
pub fn config(endpoint: &str, role: Role) -> anyhow::Result<zenoh::Config> {
    let mut c = zenoh::Config::default();
    let list = serde_json::to_string(&[endpoint]).context("endpoint list")?;
    let set = |c: &mut zenoh::Config, key: &str, value: &str| {
        c.insert_json5(key, value)
            .map_err(|e| anyhow::anyhow!("zenoh config {key} = {value}: {e}"))
    };
    set(&mut c, "mode", "\"peer\"")?;
    set(&mut c, "scouting/multicast/enabled", "false")?;
    // Express messages are one batch each: the default 2 batches per priority queue overflow as
    // soon as the transmit task is late by 2 samples on a loaded machine. 16 batches (the most),
    // and a bounded wait of 20 ms for room before a `Drop` message is dropped (a drop then shows
    // as a hole in link_seq at the import).
    set(&mut c, "transport/link/tx/queue/size/data", "16")?;
    set(
        &mut c,
        "transport/link/tx/queue/congestion_control/drop/wait_before_drop",
        "20000",
    )?;
    match role {
        Role::Listen => {
            set(&mut c, "listen/endpoints", &list)?;
            set(&mut c, "connect/endpoints", "[]")?;
        }
        Role::Connect => {
            set(&mut c, "connect/endpoints", &list)?;
            set(&mut c, "listen/endpoints", "[]")?;
            // Keep trying (in the background) while the listening side is not up yet.
            set(&mut c, "connect/exit_on_failure", "false")?;
        }
    }
    Ok(c)
}

/// Opens the session.
pub fn open(endpoint: &str, role: Role) -> anyhow::Result<zenoh::Session> {
    let cfg = config(endpoint, role)?;
    zenoh::open(cfg)
        .wait()
        .map_err(|e| anyhow::anyhow!("opening the zenoh session ({role:?} {endpoint}): {e}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn endpoints_are_checked() {
        assert!(check_endpoint("tcp/10.77.0.1:7447").is_ok());
        assert!(check_endpoint("tcp/[::1]:7447").is_ok());
        assert!(check_endpoint("tcp/radar-host.local:7447").is_ok());
        for bad in [
            "udp/1.2.3.4:1",
            "tcp/1.2.3.4",
            "tcp/1.2.3.4:0",
            "tcp/1.2.3.4:99999",
            "tcp/:7447",
            "tcp/a b:1",
        ] {
            assert!(check_endpoint(bad).is_err(), "{bad}");
        }
        assert!(config("tcp/127.0.0.1:7447", Role::Listen).is_ok());
        assert!(config("tcp/127.0.0.1:7447", Role::Connect).is_ok());
    }
}
