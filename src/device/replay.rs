//! Replays recorded fingertip inputs (a take's u) as a device, one per tick, so a take can be
//! re-run through the current pipeline and physics (`graspxr replay`, retargeting with
//! `--dynamic`). Device forces are accepted and ignored: a recording cannot be pushed.

use super::{DeviceFault, HapticDevice};
use crate::types::FingertipInput;
use glam::DVec3;

pub struct ReplayDevice {
    name: String,
    inputs: Vec<FingertipInput>,
    next: usize,
}

impl ReplayDevice {
    pub fn new(name: impl Into<String>, inputs: Vec<FingertipInput>) -> Self {
        Self {
            name: name.into(),
            inputs,
            next: 0,
        }
    }

    pub fn len(&self) -> usize {
        self.inputs.len()
    }

    pub fn is_empty(&self) -> bool {
        self.inputs.is_empty()
    }
}

impl HapticDevice for ReplayDevice {
    fn name(&self) -> &str {
        &self.name
    }

    /// One recorded input per call (the take's own tick rate); the last input repeats after
    /// the end, with [`HapticDevice::finished`] true. An empty take faults every tick with a
    /// `Copy` fault (no name copied, nothing allocated on the real-time thread).
    fn read(&mut self, _dt: f64) -> Result<FingertipInput, DeviceFault> {
        let Some(last) = self.inputs.len().checked_sub(1) else {
            return Err(DeviceFault::Other {
                why: "the take has no frames to replay; record a take first",
            });
        };
        let u = self.inputs[self.next.min(last)];
        self.next = (self.next + 1).min(self.inputs.len());
        Ok(u)
    }

    fn write_forces(&mut self, _forces: [DVec3; 2]) -> Result<(), DeviceFault> {
        Ok(())
    }

    fn zero_forces(&mut self) {}

    fn finished(&self) -> bool {
        self.next >= self.inputs.len()
    }
}
