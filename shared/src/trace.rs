//! Trace (todo)
