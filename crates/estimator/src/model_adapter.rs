//! Building a [`crate::ChairGeometry`] from the `model` crate's chair model and scene.
//! (Filled in once `model`'s API lands.)
