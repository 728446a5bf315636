//! End-to-end tests of reachcast.
