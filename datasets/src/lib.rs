//! Recordings, loaders and synthetic data for reachcast.
