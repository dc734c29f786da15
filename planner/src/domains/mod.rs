//! The planning domains: what the generic core ([`crate::search`] over [`crate::Domain`])
//! plans for. Each owns its models, samplers and step checks, uses [`crate::motion`] for joint
//! paths, and names its own steps ([`crate::Domain::step_name`]).
//!
//! * [`chair`]: a two-armed robot (the PR2) folds or unfolds a folding chair;
//! * [`cart`]: the paper's 1-D robot-and-cart world.

pub mod cart;
pub mod chair;
