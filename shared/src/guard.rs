//! What the receiving side checks before a frame may act (`no_std`).
//!
//! The plant applies a command only if every check below passes; otherwise
//! the command is **dropped, counted by kind** ([`GuardStats`]) and the
//! sample is handled as if no command had come (a miss: hold, then failsafe).
//! A rejected frame never ends the run by itself and is never applied:
//!
//! | kind ([`Reject`]) | check | JSON key under `foreign_by_kind` |
//! |---|---|---|
//! | `Length` | it is a whole sealed frame of the kind expected (byte transports: its length) | `length` |
//! | `Sender` | it came from the endpoint the handshake established | `sender` |
//! | `Mac` | its tag verifies under the run's key ([`crate::auth`]) | `mac` |
//! | `Session` | it carries this run's session nonce | `session` |
//! | `Version` | `version == FRAME_VERSION` | `version` |
//! | `Sequence` | it answers a state that was sent (`seq ≤` the awaited one; older ones are late, not foreign) | `sequence` |
//! | `Status` | it sets no status bit only the plant may set ([`crate::frame::status::PLANT_ONLY`]: `LINK_FAILSAFE`) | `status` |
//! | `NonFinite` | every `u_i` and `ẑ2_i` is finite | `non_finite` |
//! | `OutOfRange` | every `|u_i| ≤ u_max` (the vehicle's thrust limit) | `out_of_range` |
//!
//! The order is the order of the checks: a forged frame is caught by its
//! sender or its tag before its contents are looked at. `foreign_frames` is
//! the sum over all kinds.

use crate::frame::{CommandFrame, FRAME_VERSION};

/// Why a received frame was not applied.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum Reject {
    /// Not a sealed frame of the expected kind (a byte transport's message of another length).
    Length,
    /// Not from the acknowledged peer (another publisher id / socket address).
    Sender,
    /// Its MAC does not verify.
    Mac,
    /// Another run's session nonce.
    Session,
    /// A frame version this build does not speak.
    Version,
    /// Answers a state that was never sent (`seq` ahead of the awaited sample).
    Sequence,
    /// Sets a status bit only the plant sets (`LINK_FAILSAFE`).
    Status,
    /// A thrust or estimate is NaN or infinite.
    NonFinite,
    /// A thrust beyond ± the vehicle's limit.
    OutOfRange,
}

impl Reject {
    /// Every kind, in check order.
    pub const ALL: [Reject; 9] = [
        Reject::Length,
        Reject::Sender,
        Reject::Mac,
        Reject::Session,
        Reject::Version,
        Reject::Sequence,
        Reject::Status,
        Reject::NonFinite,
        Reject::OutOfRange,
    ];

    /// The JSON key of this kind (under `foreign_by_kind`).
    pub fn key(self) -> &'static str {
        match self {
            Reject::Length => "length",
            Reject::Sender => "sender",
            Reject::Mac => "mac",
            Reject::Session => "session",
            Reject::Version => "version",
            Reject::Sequence => "sequence",
            Reject::Status => "status",
            Reject::NonFinite => "non_finite",
            Reject::OutOfRange => "out_of_range",
        }
    }
}

impl core::fmt::Display for Reject {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            Reject::Length => "not a sealed frame of the expected kind",
            Reject::Sender => "not from the acknowledged peer",
            Reject::Mac => "its MAC does not verify",
            Reject::Session => "another run's session",
            Reject::Version => "unknown frame version",
            Reject::Sequence => "answers a state that was not sent",
            Reject::Status => "sets a status bit only the plant sets",
            Reject::NonFinite => "a non-finite value",
            Reject::OutOfRange => "a thrust beyond the limit",
        })
    }
}

/// Rejected frames by kind.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct GuardStats {
    counts: [u64; 9],
}

impl GuardStats {
    /// Counts one rejection.
    #[inline]
    pub fn count(&mut self, r: Reject) {
        let i = Reject::ALL.iter().position(|&k| k == r).unwrap_or(0);
        self.counts[i] = self.counts[i].saturating_add(1);
    }
    /// Rejections of one kind.
    pub fn of(&self, r: Reject) -> u64 {
        Reject::ALL.iter().position(|&k| k == r).map_or(0, |i| self.counts[i])
    }
    /// Adds another set of counts (the port's and the plant's checks).
    pub fn merge(&mut self, o: &GuardStats) {
        for (a, b) in self.counts.iter_mut().zip(o.counts.iter()) {
            *a = a.saturating_add(*b);
        }
    }
    /// All rejections (`foreign_frames`).
    pub fn total(&self) -> u64 {
        self.counts.iter().fold(0u64, |a, &b| a.saturating_add(b))
    }
    /// `(key, count)` per kind, in check order.
    pub fn by_kind(&self) -> [(&'static str, u64); 9] {
        core::array::from_fn(|i| (Reject::ALL[i].key(), self.counts[i]))
    }
}

/// The contents checks on a command (everything but sender, MAC and session,
/// which the link checks on the wire): version, sequence, finite, within ±limit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CommandCheck {
    /// The vehicle's thrust limit `u_max` (N); commands beyond ± it are rejected.
    pub u_max: f64,
}

impl CommandCheck {
    /// Checks `cmd` received while awaiting the command of sample `awaited`.
    /// A command for an older sample passes (the caller treats it as late).
    #[inline]
    pub fn check(&self, cmd: &CommandFrame, awaited: u64) -> Result<(), Reject> {
        if cmd.version != FRAME_VERSION {
            return Err(Reject::Version);
        }
        if cmd.seq > awaited {
            return Err(Reject::Sequence);
        }
        if cmd.status & crate::frame::status::PLANT_ONLY != 0 {
            return Err(Reject::Status);
        }
        if !cmd.u.iter().chain(cmd.z2hat.iter()).all(|x| x.is_finite()) {
            return Err(Reject::NonFinite);
        }
        // A small relative tolerance: the controller clamps to exactly ±u_max.
        let lim = self.u_max * (1.0 + 1e-12);
        if cmd.u.iter().any(|x| x.abs() > lim) {
            return Err(Reject::OutOfRange);
        }
        Ok(())
    }

    /// [`Self::check`] that counts a rejection in `stats`.
    #[inline]
    pub fn admit(&self, cmd: &CommandFrame, awaited: u64, stats: &mut GuardStats) -> bool {
        match self.check(cmd, awaited) {
            Ok(()) => true,
            Err(r) => {
                stats.count(r);
                false
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn good(seq: u64) -> CommandFrame {
        let mut c = CommandFrame { version: FRAME_VERSION, seq, ..Default::default() };
        c.u = [10.0, -10.0, 200.0, -200.0, 0.0, 1.0, 2.0, 3.0];
        c
    }

    #[test]
    fn accepts_a_valid_command_and_late_ones() {
        let g = CommandCheck { u_max: 200.0 };
        assert_eq!(g.check(&good(5), 5), Ok(()));
        assert_eq!(g.check(&good(4), 5), Ok(()), "late, not foreign");
    }

    #[test]
    fn rejects_each_kind() {
        let g = CommandCheck { u_max: 200.0 };
        let mut c = good(5);
        c.version = FRAME_VERSION + 1;
        assert_eq!(g.check(&c, 5), Err(Reject::Version));
        assert_eq!(g.check(&good(6), 5), Err(Reject::Sequence));
        let mut c = good(5);
        c.status = crate::frame::status::LINK_FAILSAFE | crate::frame::status::SATURATED;
        assert_eq!(g.check(&c, 5), Err(Reject::Status), "a controller claiming the plant's failsafe");
        c.status = crate::frame::status::SATURATED;
        assert_eq!(g.check(&c, 5), Ok(()));
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let mut c = good(5);
            c.u[7] = bad;
            assert_eq!(g.check(&c, 5), Err(Reject::NonFinite), "{bad}");
            let mut c = good(5);
            c.z2hat[0] = bad;
            assert_eq!(g.check(&c, 5), Err(Reject::NonFinite), "{bad}");
        }
        let mut c = good(5);
        c.u[0] = 200.001;
        assert_eq!(g.check(&c, 5), Err(Reject::OutOfRange));
        c.u[0] = -1e6;
        assert_eq!(g.check(&c, 5), Err(Reject::OutOfRange));
    }

    #[test]
    fn stats_count_by_kind() {
        let g = CommandCheck { u_max: 100.0 };
        let mut s = GuardStats::default();
        let mut c = good(1);
        assert!(!g.admit(&c, 1, &mut s)); // 200 N > 100 N
        c.u = [0.0; 8];
        assert!(g.admit(&c, 1, &mut s));
        c.u[2] = f64::NAN;
        assert!(!g.admit(&c, 1, &mut s));
        assert!(!g.admit(&c, 1, &mut s));
        s.count(Reject::Sender);
        assert_eq!(s.of(Reject::OutOfRange), 1);
        assert_eq!(s.of(Reject::NonFinite), 2);
        assert_eq!(s.of(Reject::Sender), 1);
        assert_eq!(s.total(), 4);
        let kinds = s.by_kind();
        assert_eq!(kinds.map(|k| k.0), ["length", "sender", "mac", "session", "version", "sequence", "status", "non_finite", "out_of_range"]);
        assert_eq!(kinds.iter().map(|k| k.1).sum::<u64>(), s.total());
    }
}
