//! The command-line parser of a [`Choice`]: its names, each with its line of help, so that
//! every value a setting can take is listed by `--help` in the same words as the settings
//! files.

use proto::choice::Choice;

/// A clap value parser for `T`: the names of [`Choice::CHOICES`], each with its help.
pub fn choice<T: Choice + Clone>() -> impl clap::builder::TypedValueParser<Value = T> {
    use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
    PossibleValuesParser::new(
        T::CHOICES
            .iter()
            .map(|(_, name, help)| PossibleValue::new(*name).help(*help)),
    )
    .map(|name| T::from_choice_name(&name).unwrap_or(T::CHOICES[0].0))
}
