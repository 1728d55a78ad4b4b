//! Which obstacle models a planner serving a fleet refuses (`planner-server serve`): a model
//! that leaves points of its cluster outside it puts no barrier on them, so robots among real
//! obstacles could drive into the parts it leaves out. Such a model is for the paper's tables,
//! and is served only when asked for explicitly.

use planner_core::perception::ModelKind;

/// A model [`check`] refuses: it does not hold every point of its cluster.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error(
    "model `{model}` does not hold every point of its cluster (eq. 7's ellipse leaves a \
     wall's ends outside), so its barriers do not keep robots off real obstacles; it is \
     for the paper's tables. Choose another model (the default is `{default}`), or pass \
     --allow-uncovering-model to serve it anyway",
    default = ModelKind::default()
)]
pub struct RefusedModel {
    pub model: ModelKind,
}

/// Whether a planner serving a fleet refuses `model` unless told to serve it anyway: every
/// model that is not guaranteed to contain all the points of its cluster.
pub fn refuses(model: ModelKind) -> bool {
    !model.encloses_all_points()
}

/// Whether a planner may serve a fleet with `model`: `allow_uncovering_model` serves even a
/// model that [`refuses`] names.
pub fn check(model: ModelKind, allow_uncovering_model: bool) -> Result<(), RefusedModel> {
    if refuses(model) && !allow_uncovering_model {
        Err(RefusedModel { model })
    } else {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_the_papers_ellipse_is_refused_and_only_without_the_override() {
        for model in ModelKind::ALL {
            let uncovering = model == ModelKind::EllipsePaper;
            assert_eq!(refuses(model), uncovering, "{model}");
            assert_eq!(check(model, false).is_err(), uncovering, "{model}");
            assert_eq!(check(model, true), Ok(()), "{model}");
        }
        assert!(!refuses(ModelKind::default()));
    }

    #[test]
    fn the_refusal_names_the_model_the_default_and_the_way_out() {
        let text = check(ModelKind::EllipsePaper, false)
            .expect_err("refused")
            .to_string();
        assert!(
            text.starts_with("model `ellipse-paper` does not hold"),
            "{text}"
        );
        assert!(text.contains("(the default is `ellipse-mvee`)"), "{text}");
        assert!(
            text.ends_with("pass --allow-uncovering-model to serve it anyway"),
            "{text}"
        );
    }
}
