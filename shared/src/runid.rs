//! Run ids: well-formed, and exclusive while a run uses one.
//!
//! A run id names every service, node and socket of one run
//! (`odin-ftc/<run>/state`, `odin-ftc/<run>/controller`, `@odin-ftc/<run>/plant`).
//!
//! ## Form ([`validate`], no_std)
//! 1 to [`MAX_LEN`] characters from `A–Z a–z 0–9 . _ -`, starting with a
//! letter or a digit (so it is never read as an option and never hidden).
//! [`MAX_LEN`] is the tightest of the limits the id is embedded in:
//!
//! | name | limit | longest fixed part | room for the id |
//! |---|---:|---|---:|
//! | iceoryx2 node name (`MAX_NODE_NAME_LENGTH`) | 128 | `odin-ftc/` + `/controller` (20) | 108 |
//! | iceoryx2 service name (`MAX_SERVICE_NAME_LENGTH`) | 255 | `odin-ftc/` + `/command.ev` (20) | 235 |
//! | Linux abstract socket name (`sun_path` 108 − leading NUL) | 107 | `odin-ftc/` + `/controller` (20) | **87** |
//!
//! ## Exclusivity ([`RunLock`], feature `ipc`)
//! A run takes an exclusive `flock` on `<root>/runs/<id>.lock` in the
//! private root before it opens anything. A second run with the same id is
//! refused at once and touches nothing of the first. The kernel drops the
//! lock when its process dies, so a crash never leaves an id taken.

/// Longest run id (see the table in the module documentation).
pub const MAX_LEN: usize = 87;
/// The longest fixed part around the id in any name (`odin-ftc/` + `/controller`).
pub const FIXED_PART: usize = "odin-ftc/".len() + "/controller".len();

/// Why a run id is malformed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum RunIdError {
    /// The id is empty.
    Empty,
    /// Longer than [`MAX_LEN`] bytes; its length.
    TooLong(usize),
    /// A character outside `A–Z a–z 0–9 . _ -` at this character index.
    BadChar {
        /// Character index (0-based).
        index: usize,
        /// The character.
        ch: char,
    },
    /// The first character is not a letter or a digit.
    BadStart(char),
}

impl core::fmt::Display for RunIdError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            RunIdError::Empty => write!(f, "the run id is empty"),
            RunIdError::TooLong(n) => write!(f, "the run id is {n} bytes long; at most {MAX_LEN}"),
            RunIdError::BadChar { index, ch } => {
                write!(f, "character {} ({:?}) is not allowed; use A-Z a-z 0-9 . _ -", index + 1, ch)
            }
            RunIdError::BadStart(c) => write!(f, "the run id starts with {c:?}; it must start with a letter or a digit"),
        }
    }
}

/// Checks the form of a run id.
pub fn validate(id: &str) -> Result<(), RunIdError> {
    let Some(first) = id.chars().next() else { return Err(RunIdError::Empty) };
    for (index, ch) in id.chars().enumerate() {
        if !(ch.is_ascii_alphanumeric() || matches!(ch, '.' | '_' | '-')) {
            return Err(RunIdError::BadChar { index, ch });
        }
    }
    if !first.is_ascii_alphanumeric() {
        return Err(RunIdError::BadStart(first));
    }
    if id.len() > MAX_LEN {
        return Err(RunIdError::TooLong(id.len()));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn good_ids() {
        for id in ["r1", "case1-run_7.b", "A", "0", &"x".repeat(MAX_LEN)] {
            assert_eq!(validate(id), Ok(()), "{id}");
        }
    }

    #[test]
    fn bad_ids_name_the_reason() {
        assert_eq!(validate(""), Err(RunIdError::Empty));
        assert_eq!(validate(&"x".repeat(MAX_LEN + 1)), Err(RunIdError::TooLong(MAX_LEN + 1)));
        assert_eq!(validate(&"x".repeat(300)), Err(RunIdError::TooLong(300)));
        assert_eq!(validate("a b"), Err(RunIdError::BadChar { index: 1, ch: ' ' }));
        assert_eq!(validate("ab\n"), Err(RunIdError::BadChar { index: 2, ch: '\n' }));
        assert_eq!(validate("a/b"), Err(RunIdError::BadChar { index: 1, ch: '/' }));
        assert_eq!(validate("rün"), Err(RunIdError::BadChar { index: 1, ch: 'ü' }));
        assert_eq!(validate("-x"), Err(RunIdError::BadStart('-')));
        assert_eq!(validate(".x"), Err(RunIdError::BadStart('.')));
        extern crate std;
        use std::string::ToString;
        assert!(RunIdError::TooLong(300).to_string().contains("at most 87"));
        assert!(RunIdError::BadChar { index: 1, ch: ' ' }.to_string().contains("character 2"));
    }

    #[test]
    fn limit_is_the_abstract_socket_name() {
        // sun_path is 108 bytes; an abstract name starts with a NUL.
        assert_eq!(MAX_LEN, 108 - 1 - FIXED_PART);
    }
}
