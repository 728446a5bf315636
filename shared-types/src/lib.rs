//! The wire of reachcast: what the processes exchange and how.
//!
//! [`messages`] are the fixed-size structs the processes exchange through iceoryx2 shared memory; they
//! carry frames in the channel layout of `reachcast-motion` and posteriors up to its `MAX_CLASSES`,
//! so the algorithms define the limits and the wire follows them. [`transport`] names their services,
//! fixes the services' settings, and is the one way every process opens them.
//! [`seam`] turns domain values into messages and back, the only place that knows how a message
//! encodes them; [`serve`] is the loop every process runs around its handler; [`process`] how a
//! process reports repeated warnings and its end; [`isolation`] where a launch's files live and
//! the launch's hold on them; [`probe`] what a process records of its messages' times; [`uds`]
//! the same topics over Unix domain sockets, the transport iceoryx2 is measured against.

pub mod isolation;
pub mod messages;
pub mod probe;
pub mod process;
pub mod seam;
pub mod serve;
pub mod transport;
pub mod uds;
