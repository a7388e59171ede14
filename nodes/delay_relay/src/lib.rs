//! Space-link relay: delayed, lossy, type-agnostic forwarding between two DDS domains, and a delayed RCP port.
