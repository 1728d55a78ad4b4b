//! Settings that take one of a few named values (the obstacle model, the controller, the QP
//! solver): one table per type gives every value its name, as command lines, settings files
//! and JSON spell it, and a line of help. The command line builds its parsers from these tables,
//! so this crate needs no command-line library.

/// A type whose values are a fixed set of names.
pub trait Choice: Copy + PartialEq + Send + Sync + 'static {
    /// Every value, its name, and a one-line description.
    const CHOICES: &'static [(Self, &'static str, &'static str)];

    /// The value's name.
    fn choice_name(self) -> &'static str {
        Self::CHOICES
            .iter()
            .find(|(v, _, _)| *v == self)
            .map_or("", |(_, name, _)| name)
    }

    /// The value named `name`, if any.
    fn from_choice_name(name: &str) -> Option<Self> {
        Self::CHOICES
            .iter()
            .find(|(_, n, _)| *n == name)
            .map(|(v, _, _)| *v)
    }
}
