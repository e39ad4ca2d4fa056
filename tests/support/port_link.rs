//! A minimal lock-step plant link over any `PlantPort`, for the tests of
//! ports and of the fault injector: the handshake (configuration re-sent
//! until acknowledged), then per sample: send the state, wait up to a bound
//! for *its* command, ignore stale ones (a late or duplicated answer).
//! (Included with `#[path]` by the tests that need it.)

use link::rt::now_ns;
use link::PlantPort;
use plant_sim::sim::{Link, LinkError};
use shared::frame::{CommandFrame, ConfigFrame, StateFrame};

/// See the module doc.
pub struct PortLink<P: PlantPort> {
    /// The port.
    pub port: P,
    /// How long to wait for a sample's command (ns).
    pub timeout_ns: u64,
}

impl<P: PlantPort> PortLink<P> {
    /// Re-sends `cfg` every millisecond until an accepting acknowledgement
    /// arrives, or fails after `limit_ns`.
    pub fn handshake(&mut self, cfg: &ConfigFrame, limit_ns: u64) -> Result<u64, String> {
        let end = now_ns() + limit_ns;
        loop {
            self.port.send_config(cfg).map_err(|e| e.to_string())?;
            if let Some(a) = self.port.poll_ack().map_err(|e| e.to_string())? {
                if a.nonce == cfg.nonce {
                    if a.accepted != 1 {
                        return Err(format!("refused: {}", a.reason_str()));
                    }
                    return Ok(a.pid);
                }
            }
            if now_ns() > end {
                return Err("no acknowledgement".into());
            }
            std::thread::sleep(std::time::Duration::from_millis(1));
        }
    }
}

impl<P: PlantPort> Link for PortLink<P> {
    fn exchange(&mut self, st: &StateFrame) -> Result<Option<CommandFrame>, LinkError> {
        self.port.send_state(st).map_err(|e| LinkError::Other(e.to_string()))?;
        let end = now_ns() + self.timeout_ns;
        loop {
            match self.port.recv_command_until(end).map_err(|e| LinkError::Other(e.to_string()))? {
                Some(c) if c.seq == st.seq => return Ok(Some(c)),
                Some(_) => continue,
                None => return Ok(None),
            }
        }
    }
}
