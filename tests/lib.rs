//! kerf's system tests live in this package's test targets (`tests/*.rs`):
//! checks that span the workspace rather than one crate. The library is empty.
