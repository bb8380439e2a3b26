//! Metrics (todo)
