//! The one error type of the cdmp library.
//!
//! Every variant names the culprit: the field, the degree of freedom (or joint name) and the value,
//! so that a user (and a test) can tell exactly which input was refused and why.

/// Errors of the cdmp core. Messages name the field, the DoF and the offending value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum CdmpError {
    /// A value is NaN or infinite.
    #[error("{field}[{index}] is not finite: {}", Num(*value))]
    NotFinite {
        /// Name of the input (e.g. `goal`, `demonstration.positions`).
        field: String,
        /// Flat index (DoF, or sample * n_dofs + DoF) of the value.
        index: usize,
        /// The offending value.
        value: f64,
    },
    /// Two inputs that must agree in length do not.
    #[error("{field} has length {actual}, expected {expected}")]
    SizeMismatch {
        /// Name of the input.
        field: String,
        /// The length received.
        actual: usize,
        /// The length required.
        expected: usize,
    },
    /// A scalar parameter is outside its admissible range.
    #[error("{field} = {} is invalid: {reason}", Num(*value))]
    InvalidParameter {
        /// Name of the parameter.
        field: String,
        /// The offending value.
        value: f64,
        /// What it should be.
        reason: String,
    },
    /// Joint limits with `lower >= upper`.
    #[error(
        "limits of DoF {dof}{}: lower {} must be < upper {}",
        joint_label(name),
        Num(*lower),
        Num(*upper)
    )]
    InvalidLimits {
        /// Index of the DoF.
        dof: usize,
        /// Joint name, if known (empty otherwise).
        name: String,
        /// Lower bound.
        lower: f64,
        /// Upper bound.
        upper: f64,
    },
    /// A position (goal, start, demonstration sample) on or outside the limits of a CDMP.
    #[error(
        "{field} of DoF {dof}{} = {} is not strictly inside the limits [{}, {}]",
        joint_label(name),
        Num(*value),
        Num(*lower),
        Num(*upper)
    )]
    OutsideLimits {
        /// Name of the input (e.g. `goal`, `start`, `demonstration.positions[17]`).
        field: String,
        /// Index of the DoF.
        dof: usize,
        /// Joint name, if known (empty otherwise).
        name: String,
        /// The offending value.
        value: f64,
        /// Lower limit.
        lower: f64,
        /// Upper limit.
        upper: f64,
    },
    /// Demonstration sample times that are not strictly increasing, or too few samples.
    #[error("demonstration.times: {reason}")]
    BadTimes {
        /// What is wrong (names the sample index and values).
        reason: String,
    },
    /// A joint or link name that the model does not know.
    #[error("unknown {kind} '{name}'")]
    UnknownName {
        /// `joint` or `link`.
        kind: String,
        /// The name received.
        name: String,
    },
    /// A model (URDF, skill file, config) that could not be parsed or is inconsistent.
    #[error("invalid model {source_name}: {reason}")]
    InvalidModel {
        /// The file or input.
        source_name: String,
        /// What is wrong.
        reason: String,
    },
    /// A Cartesian goal that the inverse kinematics could not reach inside the limits.
    #[error(
        "target {target:?} m is not reachable inside the limits: best residual {} m",
        Num(*residual_m)
    )]
    Unreachable {
        /// The target point [m, world].
        target: [f64; 3],
        /// The smallest distance reached [m].
        residual_m: f64,
    },
    /// An operation that this component does not offer (e.g. the online mode of a planner
    /// without a dynamical system).
    #[error("{what} is not supported: {reason}")]
    Unsupported {
        /// The operation asked for.
        what: String,
        /// Why not, and what to use instead.
        reason: String,
    },
    /// A rollout evaluator (a simulator bridge, a model) failed to evaluate a rollout.
    #[error("evaluator {evaluator} failed: {reason}")]
    Evaluation {
        /// Which evaluator (e.g. the bridge namespace).
        evaluator: String,
        /// What went wrong.
        reason: String,
    },
}

/// A number as error messages print it: compact at the extremes (`-1e308`, `1e-9`, no 309
/// digits), as Rust prints it otherwise (the shortest form that reads back to the same value).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Num(pub f64);

impl std::fmt::Display for Num {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let a = self.0.abs();
        if self.0.is_finite() && (a >= 1e9 || (a != 0.0 && a < 1e-6)) {
            write!(f, "{:e}", self.0)
        } else {
            write!(f, "{}", self.0)
        }
    }
}

/// ` (joint_name)` when a name is known, nothing otherwise.
fn joint_label(name: &str) -> String {
    if name.is_empty() {
        String::new()
    } else {
        format!(" ({name})")
    }
}

/// Result alias of the cdmp library.
pub type Result<T> = std::result::Result<T, CdmpError>;

/// Checks that every value of `values` is finite; names `field` and the index otherwise.
pub fn check_finite(field: &str, values: &[f64]) -> Result<()> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(CdmpError::NotFinite {
            field: field.to_string(),
            index,
            value: values[index],
        }),
        None => Ok(()),
    }
}

/// Checks that `actual == expected`, naming `field` otherwise.
pub fn check_len(field: &str, actual: usize, expected: usize) -> Result<()> {
    if actual == expected {
        Ok(())
    } else {
        Err(CdmpError::SizeMismatch {
            field: field.to_string(),
            actual,
            expected,
        })
    }
}

/// The value named `name` in `table` (`(name, value)` pairs): the one parser of the name enums
/// (`FromStr` of [`crate::planning::PlannerKind`], [`crate::learning::TaskKind`],
/// [`crate::tasks::ball_drop::PolicyKind`], and [`crate::learning::parse_noise_mode`]).
///
/// # Errors
/// [`CdmpError::UnknownName`] with the `kind` built from the table's names and `name` as given.
pub(crate) fn parse_name<T: Copy>(
    name: &str,
    table: &[(&str, T)],
    kind: impl FnOnce(&[&str]) -> String,
) -> Result<T> {
    match table.iter().find(|(n, _)| *n == name) {
        Some(&(_, value)) => Ok(value),
        None => {
            let names: Vec<&str> = table.iter().map(|&(n, _)| n).collect();
            Err(CdmpError::UnknownName {
                kind: kind(&names),
                name: name.to_string(),
            })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_print_extreme_numbers_compactly() {
        let e = CdmpError::InvalidLimits {
            dof: 0,
            name: "a".into(),
            lower: -1e308,
            upper: -1e308,
        };
        assert_eq!(
            e.to_string(),
            "limits of DoF 0 (a): lower -1e308 must be < upper -1e308"
        );
        let e = CdmpError::InvalidParameter {
            field: "dt".into(),
            value: 1e-9,
            reason: "too small".into(),
        };
        assert_eq!(e.to_string(), "dt = 1e-9 is invalid: too small");
        assert_eq!(Num(0.25).to_string(), "0.25");
        assert_eq!(Num(f64::NAN).to_string(), "NaN");
        assert_eq!(Num(-123456.5).to_string(), "-123456.5");
    }
}
