//! Plain data every layer shares: what a device reads (fingertip input), what the hand is
//! (morphology, shape θ), what one tick produced (the pipeline's output and the tick
//! record), and why a device failed (`Copy` fault kinds the real-time thread can carry).
//!
//! A leaf: nothing here imports another module of the crate except `math` (poses). The
//! types used to live in `grasp` and `record`, which made every device, the renderer, audio
//! and takes depend on the grasp maths only to name its outputs; they are re-exported at
//! their old paths (`grasp::grasper::FingertipInput`, `record::TickRecord`, …), so both
//! paths name the same type. Behaviour that needs the grasp maths (eq 5–7's fingertip
//! placement, the update itself) stays in `grasp`.

pub mod fault;
pub mod input;
pub mod output;
pub mod record;
pub mod shape;

pub use fault::DeviceFault;
pub use input::FingertipInput;
pub use output::{Degeneracy, Grasper, ObjectLoad, PipelineOutput, ProxyContact, Wrench};
pub use record::{MAX_OBJECTS, TickRecord};
pub use shape::{FingerShape, HandShape, MAX_FINGERS, Morphology, UnknownMorphology};
