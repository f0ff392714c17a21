//! The `[user_law]` table of a controller file: the parameters of a law of the user's
//! own, read and checked by that law, each error naming `user_law.NAME` and its range.

use super::error::check;
use super::{ControllerConfig, ControllerConfigError};

impl ControllerConfig {
    /// The `[user_law]` parameter `name`, or `default` when the file does not give it;
    /// refused unless finite and `ok` (`allowed` says the range, as every error does).
    pub fn user_law_value(
        &self,
        name: &str,
        default: f64,
        ok: impl Fn(f64) -> bool,
        allowed: &str,
    ) -> Result<f64, ControllerConfigError> {
        let value = self.user_law.get(name).copied().unwrap_or(default);
        check(&format!("user_law.{name}"), value, ok, allowed)?;
        Ok(value)
    }

    /// Refuses a `[user_law]` parameter that is not one of `known` (a misspelt name
    /// would otherwise silently leave its default in force), naming `law`.
    pub fn check_user_law_names(
        &self,
        law: &str,
        known: &[&str],
    ) -> Result<(), ControllerConfigError> {
        match self.user_law.keys().find(|k| !known.contains(&k.as_str())) {
            None => Ok(()),
            Some(name) => Err(ControllerConfigError::UnknownField {
                field: format!("user_law.{name}"),
                law: law.to_owned(),
                allowed: if known.is_empty() {
                    "none: this law takes no [user_law] parameters".to_owned()
                } else {
                    known.join(", ")
                },
            }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_user_law_reads_its_values_and_refuses_bad_or_unknown_ones() {
        let cfg = ControllerConfig::from_toml_str("[user_law]\nkp = 0.5\nkd = -1.0\n").unwrap();
        let pos = |v: f64| v > 0.0;
        assert_eq!(cfg.user_law_value("kp", 1.0, pos, "> 0").unwrap(), 0.5);
        assert_eq!(cfg.user_law_value("ki", 2.0, pos, "> 0").unwrap(), 2.0);
        let e = cfg.user_law_value("kd", 1.0, pos, "> 0").unwrap_err();
        assert_eq!(
            e.to_string(),
            "user_law.kd = -1 is out of range (allowed: > 0)"
        );
        assert_eq!(e.field(), Some("user_law.kd"));
        cfg.check_user_law_names("pd", &["kp", "kd"]).unwrap();
        let e = cfg.check_user_law_names("pd", &["kp"]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "user_law.kd is not a parameter of pd (allowed: kp)"
        );
        let e = cfg
            .check_user_law_names("the paper's controller", &[])
            .unwrap_err();
        assert!(
            e.to_string().contains("takes no [user_law] parameters"),
            "{e}"
        );
        let nan = ControllerConfig::from_toml_str("[user_law]\nkp = nan\n").unwrap();
        let e = nan.user_law_value("kp", 1.0, pos, "> 0").unwrap_err();
        assert!(matches!(e, ControllerConfigError::NotFinite { .. }), "{e}");
    }
}
