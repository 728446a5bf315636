//! Latency measurement of reachcast's stages.
