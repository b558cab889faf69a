//! The vehicle (MODEL.md §2): body road load, traction motor, and the DC-side demand P_d they
//! produce from a cycle. Everything the plant needs from the vehicle is in [`demand::Demand`].
pub mod body;
pub mod demand;
pub mod motor;
