//! GOTO navigation.
