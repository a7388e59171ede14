//! RCP gateway: TCP server for operators, sessions, control lock, robot-side command queue, dispatch to planners.
