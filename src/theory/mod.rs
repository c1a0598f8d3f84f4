//! Closed-form and Sonine-approximation theory (being written).
