//! Event-driven molecular dynamics of the same rough spheres (being written).
