//! Built-in studies.
