//! # sibap — the SIB skeletal-animation container
//!
//! Reference implementation of the SIB format (`spec/SIB.md`): a compressed container
//! for joint-angle streams (MPEG-4 body animation parameters, motion capture) built on
//! the *BAP-Indexing* and *BAP-Sparsing* coding of Chattopadhyay, Bhandarkar and Li
//! (IEEE Trans. Multimedia, 2007).
//!
//! The crate is split by concept:
//!
//! | module | what it holds |
//! |---|---|
//! | [`container`] | the SIB byte format: model, canonical writer, streaming parser, decoder, limits, errors |
//! | [`codec`] | the encoder: indexing, sparsing, closed-loop quantization, parameter search |
//! | [`motion`] | motion files (ASF/AMC, BVH, MPEG-4 BAP text) into one in-memory [`motion::Motion`] |
//! | [`kinematics`] | forward kinematics: world joint positions per frame |
//! | [`metrics`] | error measures: DEF (paper eqs. 8-9), max joint error, angle-space error |
//! | [`baseline`] | an MPEG-4-FBA-style predictive arithmetic-coded baseline, for comparison |
//! | [`demo`] | a small built-in motion, so the tools run without any input file |

pub mod baseline;
pub mod codec;
pub mod conformance;
pub mod container;
pub mod demo;
pub mod evaluation;
pub mod fuzzing;
pub mod kinematics;
pub mod metrics;
pub mod motion;
pub mod validator;
