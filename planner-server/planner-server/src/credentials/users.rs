//! The passwords and the router's user/password dictionary: how a password is drawn, and the
//! `user:password` text zenoh reads, written for a new fleet and read back for a rotation.

use rand::Rng;
use std::collections::BTreeMap;

/// Length of generated passwords, from 62 symbols: about 190 bits.
pub(super) const PASSWORD_CHARS: usize = 32;

/// A random password of [`PASSWORD_CHARS`] letters and digits.
pub fn password(rng: &mut impl Rng) -> String {
    (0..PASSWORD_CHARS)
        .map(|_| rng.sample(rand::distr::Alphanumeric) as char)
        .collect()
}

/// The router's dictionary text for `passwords` (user -> password).
pub fn users_text(passwords: &BTreeMap<String, String>) -> String {
    passwords
        .iter()
        .map(|(user, pw)| format!("{user}:{pw}\n"))
        .collect()
}

/// Parses a dictionary written by [`users_text`].
pub fn parse_users(text: &str) -> BTreeMap<String, String> {
    text.lines()
        .filter_map(|l| l.trim().split_once(':'))
        .map(|(u, p)| (u.trim().to_string(), p.trim().to_string()))
        .collect()
}
