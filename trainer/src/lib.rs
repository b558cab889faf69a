//! Training of the HESS actor network (behavioural cloning, TD3, DRL-BC).
//!
//! Not implemented yet: this crate reserves its place in the workspace. See README.md.
