//! Offline identification from a logged CSV (filled in below).
