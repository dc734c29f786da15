//! The simulator of the multi-step manipulation planner (filled by a later issue).
//!
//! Its place in the pipeline: it stands in for the PR2's drivers and its head camera. It will
//! integrate commanded joints, move the chair when it is held correctly, close grippers on
//! grasp points, render tag detections with noise (the estimator's `synthetic` module already
//! makes them from a known chair state), and inject faults (slipping or missed grasps, a bumped
//! chair, a blocked arm). A real robot replaces it with drivers that speak the same messages.
//!
//! Nothing is implemented here yet: the crate exists so that the workspace has the layout of
//! `docs/ARCHITECTURE.md`.
