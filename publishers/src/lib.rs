//! The sensor process of reachcast.
