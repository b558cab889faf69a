//! Training of the HESS actor network. Today it holds only the placeholder fit ([`placeholder`]:
//! a deterministic least-squares fit of the network to a documented power-split rule, the blob the
//! firmware ships until a trained one replaces it); behavioural cloning, TD3 and DRL-BC will live
//! here too (see README.md).
pub mod placeholder;
