//! The reachcast command-line tool.
