//! Supervisor: starts the node set of a scenario config, prefixes logs, restarts crashed nodes, stops all on Ctrl-C.
