//! The scene of the task (`[ball_drop]` of `config/scenes.toml`): start posture, cup, ball and
//! the board.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::error::{CdmpError, Result};

/// `[ball_drop.cup]` of scenes.toml.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CupSpec {
    /// Centre of the floor's top face [m, world].
    pub position: [f64; 3],
    /// Inner radius [m].
    pub radius: f64,
    /// Wall height above the floor [m].
    pub height: f64,
}

/// `[ball_drop.ball]` of scenes.toml.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BallSpec {
    /// Radius [m] (paper: 0.012).
    pub radius: f64,
    /// Held at end effector + offset [m, world].
    pub offset: [f64; 3],
}

/// One `[[ball_drop.obstacles]]` box of scenes.toml.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BoxSpec {
    /// Obstacle id.
    pub id: String,
    /// `"box"` (others are ignored by the task).
    pub shape: String,
    /// Full extents [m].
    pub size: [f64; 3],
    /// Centre [m, world].
    pub position: [f64; 3],
}

/// The `[ball_drop]` table of scenes.toml (the fields the task needs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BallDropScene {
    /// `x_0` of Eq. 41 [m].
    pub start_ee: [f64; 3],
    /// Start posture: joint -> position [rad].
    pub start: BTreeMap<String, f64>,
    /// The real cup.
    pub cup: CupSpec,
    /// The ball.
    pub ball: BallSpec,
    /// Obstacles; the first box is the board of Eq. 30-31.
    #[serde(default)]
    pub obstacles: Vec<BoxSpec>,
}

impl BallDropScene {
    /// Parses the `[ball_drop]` table of a scenes.toml text; `source_name` names it in errors.
    ///
    /// # Errors
    /// [`CdmpError::InvalidModel`] naming the file and the missing or bad key.
    pub fn from_toml_str(text: &str, source_name: &str) -> Result<Self> {
        #[derive(Deserialize)]
        struct File {
            ball_drop: BallDropScene,
        }
        let f: File = toml::from_str(text).map_err(|e| CdmpError::InvalidModel {
            source_name: source_name.to_string(),
            reason: format!("[ball_drop]: {e}"),
        })?;
        Ok(f.ball_drop)
    }

    /// The board: the first box obstacle.
    pub fn board(&self) -> Option<&BoxSpec> {
        self.obstacles.iter().find(|o| o.shape == "box")
    }
}
