//! The sensor process of reachcast: it will publish one `SensorFrame` every 10 ms from the
//! simulator, a recorded session or the real two-Myo recordings. Until the transport lands, the
//! same sources run in-process through `reachcast demo`.
